"""The reference renderer (a development and test tool; not in the extension zip): the
add-on's fiber curves path-traced with the baked table itself as each fiber's BCSDF.

Mitsuba 3 (``llvm_ad_rgb``) intersects rays with the curves (its ``linearcurve``
shape, built from the Catmull-Rom curves Cycles renders, subdivided); the shading is
numpy, wavefront over all paths of a pass:

- the BCSDF is a table S(w_i -> w_o) in 1/sr averaged over the fiber's rotation psi
  (``fit.psi_average``), interpolated linearly in sin(theta_i) and binned in the exit
  direction exactly as ``tables.Table.eval`` does; or a closure's values on such a grid
  (``TableBCSDF.from_closure``), to check this renderer against Cycles' own closure;
- a fiber is a far-field scatterer, as the table is: radiance leaving any point of its
  width toward w_o is  integral S(w_i, w_o) L(w_i) cos(theta_i) dw_i  (the mean over
  the width that ``test_closure_render`` pins Cycles to); a direction into the fiber
  continues from where it leaves the tube (computed from the segment's axis), so a
  fiber never shadows its own transmission;
- next-event estimation to the sun (a uniform cone of its angular diameter), the
  uniform world reached by BCSDF-sampled directions; exit directions drawn from the
  table's own exit distribution at the known direction's incidence (reciprocity)
  mixed with 10 % uniform directions, so the estimator is unbiased for any table;
  Russian roulette after four bounces.

Not a Mitsuba ``BSDF`` plugin: Mitsuba's surface integrators would shadow a tube's
transmission with its own far wall and offset rays by ~5e-6 scene units, the size of
a fiber. Pixels use a box filter (set Cycles' ``pixel_filter_type`` to BOX, width 1).

Run as ``python scripts/reference_renderer.py SCENE.npz [MORE.npz ...]`` (each gets
SCENE.reference.npz), which ``render_in_subprocess`` does for a caller.
"""
