#!/usr/bin/env python3
"""Link the ROS node executables of biped_locomotion into <prefix>/lib/biped_locomotion/.

pip ignores setup.cfg's ``install_scripts`` and puts console scripts into <prefix>/bin,
but ROS tools (``ros2 run``, launch's ``Node(executable=...)``) look in
<prefix>/lib/<package>/. This links every console-script entry point of the installed
distribution whose name ends in ``_node`` (read with importlib.metadata) from bin/
into lib/biped_locomotion/, and removes links left over from nodes that are gone.

Run it with the venv's interpreter: ``.venv/bin/python tools/link_executables.py``.
"""
import argparse
import importlib.metadata as metadata
import os
import sys
from pathlib import Path

DISTRIBUTION = "biped_locomotion"
PACKAGE = "biped_locomotion"


def node_executables(distribution=DISTRIBUTION):
    """Names of the console scripts of `distribution` that end in ``_node``."""
    dist = metadata.distribution(distribution)
    return sorted(
        ep.name
        for ep in dist.entry_points
        if ep.group == "console_scripts" and ep.name.endswith("_node")
    )


def link(prefix, names):
    bin_dir = prefix / "bin"
    lib_dir = prefix / "lib" / PACKAGE
    lib_dir.mkdir(parents=True, exist_ok=True)
    missing = [n for n in names if not (bin_dir / n).is_file()]
    if missing:
        raise SystemExit(f"link_executables: not in {bin_dir}: {', '.join(missing)}")
    # Drop stale links of nodes that no longer exist (only our own symlinks into bin/).
    for entry in lib_dir.iterdir():
        if entry.is_symlink() and entry.name.endswith("_node") and entry.name not in names:
            if os.readlink(entry).startswith(os.path.relpath(bin_dir, lib_dir)):
                entry.unlink()
    for name in names:
        dest = lib_dir / name
        target = os.path.relpath(bin_dir / name, lib_dir)
        if dest.is_symlink() and os.readlink(dest) == target:
            continue
        if dest.exists() or dest.is_symlink():
            dest.unlink()
        dest.symlink_to(target)
    return lib_dir


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--prefix", type=Path, default=Path(sys.prefix),
                        help="install prefix (default: this interpreter's, i.e. the venv)")
    parser.add_argument("--list", action="store_true", help="only print the node executables")
    args = parser.parse_args(argv)
    names = node_executables()
    if args.list:
        print("\n".join(names))
        return 0
    lib_dir = link(args.prefix, names)
    print(f"linked {len(names)} node executable(s) into {lib_dir}: {' '.join(names) or '-'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
