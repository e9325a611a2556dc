"""Runs `fpik paper` and refreshes the README's Results section and docs/results/ figures.

Usage: python scripts/update_readme_results.py [--out DIR]
"""

import argparse
from pathlib import Path

from fpik_pin.experiments.paper import publish_results, reproduce_paper

ROOT = Path(__file__).resolve().parent.parent

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--out", default=str(ROOT / "paper_out"), help="fpik paper output directory"
    )
    args = parser.parse_args()
    outputs = reproduce_paper(args.out, command="python scripts/update_readme_results.py")
    print(publish_results(outputs, ROOT / "README.md", ROOT / "docs" / "results"))
