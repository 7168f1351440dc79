"""DVC stage `estimate`: 2D store -> 3D store (camera frame and world frame) for the imitator.

``joints_3d_camera`` is the estimate in the camera frame (pose + trajectory);
``joints_3d`` the world-frame motion (Z up, feet on the ground, the humanoid's bone
lengths), through the input's extrinsics when it has them, else with up and ground
recovered from the motion (posetriplet/estimator/world.py documents how).
"""

from common import config_from, parser, run

from posetriplet.estimator.jobs import estimate_files


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--model", required=True, help="estimator checkpoint from the train stage")
    p.add_argument("--input", required=True, help="2D motion store (joints_2d + camera intrinsics)")
    p.add_argument("--out", required=True, help="3D motion store to write")
    args = p.parse_args()
    result = estimate_files(args.model, args.input, args.out, config_from(args), round=args.round)
    print(f"wrote {args.out}: {len(result)} sequences, {result.num_frames} frames")


if __name__ == "__main__":
    run(main)
