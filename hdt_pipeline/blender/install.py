"""Install the ``hdt_btf`` add-on into a Blender and enable it (run *with Blender's Python*).

``blender --background --python hdt_pipeline/blender/install.py`` (a Blender
install), or ``.venv-blender/bin/python hdt_pipeline/blender/install.py`` (the
``bpy`` wheel, ``make blender-venv``): copies ``hdt_pipeline/blender/hdt_btf/``
into the user's add-ons folder, enables it and saves the preferences, so every
USD import in that Blender turns hdt materials into Cycles OSL BTF materials.
``--scripts-dir DIR`` installs under ``DIR/addons`` instead and saves nothing.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
ADDON = "hdt_btf"


def main() -> None:
    import addon_utils  # after bpy, which puts Blender's script modules on sys.path

    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    p = argparse.ArgumentParser(prog="install.py")
    p.add_argument("--scripts-dir", help="install under DIR/addons; do not save preferences")
    args = p.parse_args(argv)
    if args.scripts_dir:
        addons = os.path.join(os.path.abspath(args.scripts_dir), "addons")
    else:
        addons = bpy.utils.user_resource("SCRIPTS", path="addons", create=True)
    target = os.path.join(addons, ADDON)
    if os.path.isdir(target):
        shutil.rmtree(target)
    os.makedirs(addons, exist_ok=True)
    shutil.copytree(os.path.join(HERE, ADDON), target, ignore=shutil.ignore_patterns("__pycache__"))
    if addons not in sys.path:
        sys.path.append(addons)
    module = addon_utils.enable(ADDON, default_set=True, persistent=True)
    if module is None:
        raise SystemExit(f"install.py: Blender could not enable {ADDON} from {target}")
    if not args.scripts_dir:
        bpy.ops.wm.save_userpref()
    print(f"{ADDON} enabled from {target}")


if __name__ == "__main__":
    main()
