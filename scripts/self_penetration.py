"""Survey the motion library for poses that push one body part into another (docs/data.md).

    python scripts/self_penetration.py                      # every library motion, every 4th frame
    python scripts/self_penetration.py --motions hold_wave run_twist_00 --every 1

Prints, per motion whose worst frame reaches deeper than the rest pose's own overlap plus
`--slack`, the depth and the two joints' parts, deepest first (`ngif_train.synth.penetration`).
"""

import argparse

from tqdm import tqdm

from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.smpl_tree import JOINT_NAMES
from ngif_train.synth.motions import MOTIONS, motion_poses
from ngif_train.synth.penetration import REST_OVERLAP, penetration


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--motions", nargs="+", default=list(MOTIONS), choices=list(MOTIONS), metavar="NAME")
    parser.add_argument("--every", type=int, default=4, help="every k-th frame of each motion (default 4)")
    parser.add_argument("--slack", type=float, default=0.005, help="m beyond the rest overlap to report")
    args = parser.parse_args()
    body = load_mannequin()
    worst = {}
    for name in tqdm(args.motions, desc="motions", dynamic_ncols=True):
        poses = motion_poses(name)[:: args.every]
        depth, pair = max(penetration(body, pose) for pose in poses)
        worst[name] = (depth, pair)
    beyond = f"{args.slack * 1000:.0f} mm"
    print(f"rest-pose overlap {REST_OVERLAP * 1000:.0f} mm; motions beyond it by more than {beyond}:")
    for name, (depth, (a, b)) in sorted(worst.items(), key=lambda kv: -kv[1][0]):
        if depth > REST_OVERLAP + args.slack:
            print(f"{name:24s} {depth * 1000:6.1f} mm  {JOINT_NAMES[a]} into {JOINT_NAMES[b]}")
    print(f"{sum(d > REST_OVERLAP + args.slack for d, _ in worst.values())} of {len(worst)} motions")


if __name__ == "__main__":
    main()
