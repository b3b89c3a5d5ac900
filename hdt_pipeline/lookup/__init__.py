"""The BTF lookup below both mapping and rendering: condition taps and weights of a
direction pair (:mod:`.conditions`, registry ``INTERPOLATIONS`` in :mod:`.registry`),
the local frame of a surface point (:mod:`.local_frame`), and the shading of surface
samples (:mod:`.shading`: tile coordinates -> source map -> exemplar texel, bilinear);
kernels in :mod:`._kernels`."""
