"""Build (or resume) an S2HGD-style dataset.

    python scripts/build_dataset.py --config configs/data/tiny.yaml [--shard K/N] [key=value ...]

Shards are numbered from 0 (K in 0..N-1). The run that finds every scene present merges the
dataset and prints its card. A merged dataset with no sample at all is an error (exit 2, one
line on stderr saying how many scenes were dropped and why).
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from s2hgrasp.cli import check_config_file, check_writable_dir, main_wrapper
from s2hgrasp.sharding import Shard

if TYPE_CHECKING:  # the real imports take seconds: main() makes them after the cheap checks
    from s2hgrasp.data.card import DatasetCard
    from s2hgrasp.data.config import BuildConfig

_WHY = {
    "no_valid_grasp": "every grasp touches the table in that pose (table_clearance={clearance} m"
    "; {share:.0f}% of (grasp, pose) pairs touch it: synthesize table-aware grasps)",
    "missing_grasp_file": "no grasp file in {grasps}",
    "no_visible_view": "no camera view sees enough object and table points",
}


def _empty_message(card: DatasetCard, config: BuildConfig) -> str:
    """One line: why a merged dataset has no sample (the card's dropped-scene counts)."""
    fields = {
        "clearance": config.table_clearance,
        "share": 100 * card.touching_table_share,
        "grasps": config.grasps,
    }
    reasons = "; ".join(
        f"{count} {reason}: {_WHY.get(reason, reason).format(**fields)}"
        for reason, count in card.dropped_scenes.items()
    )
    return (
        f"error: {config.out}: 0 samples: all {card.scenes_total} scenes were dropped "
        f"({reasons or 'no scenes'})"
    )


@main_wrapper("build_dataset.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--config", required=True, help="YAML file (configs/data/NAME.yaml)")
    parser.add_argument("--shard", default="0/1", help="K/N: build units K, K+N, ... (0-based)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("overrides", nargs="*", help="key=value config overrides")
    args = parser.parse_args(argv)
    check_config_file(args.config)
    from s2hgrasp.config import load_config
    from s2hgrasp.data.builder import build_dataset
    from s2hgrasp.data.card import format_card
    from s2hgrasp.data.config import BuildConfig

    config = load_config(BuildConfig, args.config, args.overrides)
    shard = Shard.parse(args.shard)
    check_writable_dir(config.out, what="out")
    result = build_dataset(config=config, shard=shard, progress=not args.no_progress)
    print(
        f"shard {shard}: {result.built} scenes built, {result.skipped} already done, "
        f"{result.views_rendered} views in {result.seconds:.1f} s "
        f"({result.views_per_second:.1f} views/s)"
    )
    if result.card is None:
        print(f"{result.out}: waiting for the other shards before merging")
    else:
        print(format_card(result.card))
        if result.card.samples == 0:
            print(_empty_message(result.card, config), file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
