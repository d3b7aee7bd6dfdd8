"""The `eps-sim` command line (placeholder while the subcommands land)."""
import sys


def main(argv=None) -> int:
    print("eps-sim", file=sys.stderr)
    return 0
