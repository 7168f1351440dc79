"""DVC stage `project`: world-frame 3D motion -> 2D-3D training pairs for the estimator.

Every sequence is seen by ``project.cameras_per_sequence`` cameras (in round 0
``project.round0_cameras_per_sequence``, when set), a share
``project.learned_fraction`` of them learned (a camera generator trained here against
the real unlabeled 2D with a least-squares GAN), the rest heuristic random cameras
(the ``camera`` section); see posetriplet/projector/project.py.
"""

from common import config_from, parser, run

from posetriplet.projector.project import project_files


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--motion", required=True, nargs="+",
                   help="3D motion store(s) (world joints_3d), e.g. the imitator's and the re-imitator's")
    p.add_argument("--real-2d", help="unlabeled real 2D store (needed when learned_fraction > 0)")
    p.add_argument("--out", required=True, help="2D-3D pair store to write")
    p.add_argument("--info", help="JSON with view counts and the GAN's loss log")
    args = p.parse_args()
    result = project_files(args.motion, args.real_2d, args.out, config_from(args), round=args.round,
                           info_out=args.info)
    info = result.info
    print(f"wrote {args.out}: {len(result.pairs)} sequences ({info['heuristic_views']} heuristic views, "
          f"{info['learned_windows']} learned windows, {info['learned_fallbacks']} fallbacks)")


if __name__ == "__main__":
    run(main)
