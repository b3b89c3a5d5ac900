"""Blender: the ``hdt_btf`` add-on (a USD import hook, :mod:`.hdt_btf`), its installer and driver.

``hdt_btf/`` and the scripts ``install.py`` and ``render_asset.py`` run inside
Blender (its Python and modules only); :mod:`.driver` runs in the project's
Python and starts Blender as a subprocess.
"""
