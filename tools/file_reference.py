"""Write docs/reference/files.md from the package's schemas (the file reference in the repository).

    python tools/file_reference.py [--check]

``--check`` exits 1 (writing nothing) when the committed page differs from what the schemas give.
"""

import argparse
import sys
from pathlib import Path

from srspm_ctrl.file_reference import render

PAGE = Path(__file__).resolve().parent.parent / "docs" / "reference" / "files.md"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only say whether the page is stale")
    args = parser.parse_args(argv)
    text = render()
    current = PAGE.read_text(encoding="utf-8") if PAGE.is_file() else ""
    if args.check:
        print("docs/reference/files.md is " + ("up to date" if current == text else "stale: run tools/file_reference.py"))
        return 0 if current == text else 1
    PAGE.write_text(text, encoding="utf-8")
    print(f"wrote {PAGE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
