"""DVC stage `bootstrap`: no data -> round 0's reference motion (a procedural motion prior).

The loop's first 3D: sequences of a gait along random root paths, gestures and crouches,
generated in the humanoid's joint space from hand-set rules (posetriplet/imitator/bootstrap.py)
and written as world-frame joints; `imitate_r0` makes them physical.
"""

from common import config_from, parser, run

from posetriplet.config import to_dict
from posetriplet.store import make_provenance, write_store


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="reference motion store to write")
    args = p.parse_args()
    config = config_from(args)
    from posetriplet.imitator.bootstrap import bootstrap_motion
    from posetriplet.imitator.imitate import humanoid_attrs, make_humanoid

    humanoid = make_humanoid(config)
    motion = bootstrap_motion(humanoid, config.bootstrap, config.imitator.trajectory, config.imitator.env.control_fps)
    motion.attrs["humanoid"] = humanoid_attrs(humanoid)
    settings = {"bootstrap": to_dict(config.bootstrap), "trajectory": to_dict(config.imitator.trajectory),
                "humanoid": to_dict(config.imitator.humanoid)}
    write_store(args.out, motion, make_provenance("bootstrap", settings, {}, args.round))
    print(f"wrote {args.out}: {len(motion)} sequences, {motion.num_frames} frames")


if __name__ == "__main__":
    run(main)
