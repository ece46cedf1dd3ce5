"""Build (or resume) an S2HGD-style dataset.

    python scripts/build_dataset.py --config configs/data/tiny.yaml [--shard K/N] [key=value ...]

Shards are numbered from 0 (K in 0..N-1). The run that finds every scene present merges the
dataset and prints its card.
"""

from __future__ import annotations

import argparse
import sys

from s2hgrasp.config import ConfigError, load_config
from s2hgrasp.data.builder import build_dataset, parse_shard
from s2hgrasp.data.card import format_card
from s2hgrasp.data.config import BuildConfig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--config", required=True, help="YAML file (configs/data/NAME.yaml)")
    parser.add_argument("--shard", default="0/1", help="K/N: build units K, K+N, ... (0-based)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("overrides", nargs="*", help="key=value config overrides")
    args = parser.parse_args(argv)
    try:
        config = load_config(BuildConfig, args.config, args.overrides)
        shard = parse_shard(args.shard)
        result = build_dataset(config=config, shard=shard, progress=not args.no_progress)
    except (ConfigError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"shard {shard[0]}/{shard[1]}: {result.built} scenes built, {result.skipped} already done, "
        f"{result.views_rendered} views in {result.seconds:.1f} s "
        f"({result.views_per_second:.1f} views/s)"
    )
    if result.card is None:
        print(f"{result.out}: waiting for the other shards before merging")
    else:
        print(format_card(result.card))
    return 0


if __name__ == "__main__":
    sys.exit(main())
