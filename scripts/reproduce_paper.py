"""Thin wrapper of `fpik paper`: reproduce Section 4 of the paper into a directory.

Usage: python scripts/reproduce_paper.py --out DIR [--quick] [--quiet]
"""

import sys

from fpik_pin.cli import main

if __name__ == "__main__":
    sys.exit(main(["paper", *sys.argv[1:]]))
