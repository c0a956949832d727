"""The paper's method: per-PC constrained cubic B-spline trajectories (no writers, no speech, no USD here).

Modules, each importing only those above it:
- ``spline``: clamped cubic B-splines as banded linear maps of their control points;
- ``qp.banded``: the compiled banded interior point (``qp.backends``: Clarabel, DAQP, the eq. (5) iteration);
- ``problem``: a line's QP in banded form (targets, ranges, |S″| ≤ γ, the envelope, the energy term);
- ``kkt``: the KKT residuals every answer is checked with;
- ``ipm``: a line's components stacked and solved on the fast path;
- ``policies``: the smallest feasible γ or widening by LP, what each policy solves;
- ``solve``: ``solve_line``, the SolveReport;
- ``problems_file``: the ``assetgen solve`` JSON format.
"""
