"""PySPH 2-D dam break set up like sphkit's ``configs/dam_break.yaml`` (run in PySPH's venv).

Based on PySPH 1.0b2 ``pysph/examples/dam_break_2d.py`` (WCSPHScheme with solid particles,
WendlandQuintic = Wendland C2 in 2-D, PECIntegrator + WCSPHStep, TaitEOS γ = 7,
c0 = 10√(2g·2), α = 0.1, Hughes–Graham wall clamp: TaitEOSHGCorrection evaluates the wall
pressure from max(ρ_w, ρ0), the integrated ρ_w stays unclamped), with what that example
does not do consistently fixed, so that the run is the same problem as sphkit's:

* mass = ρ0 dx² and h = hdx·dx from ``--dx`` (the example sets both from its module-level
  dx = 0.03 whatever ``--dx`` is);
* constant h (``update_h`` off, ``fixed_h``), as sphkit; the example uses Ferrari's h update;
* sphkit's lattice: fluid at (i + ½)dx in [0, 1] × [0, 2], wall layers at (k + ½)dx behind
  the faces x = 0, x = 4, y = 0 of a 4 × 4 tank, n = ⌈2h/dx⌉ layers (sphkit ``layers: auto``),
  corners filled by the same lattice; hydrostatic initial density (sphkit's initial state;
  ``--uniform-density`` for the example's ρ = ρ0);
* XSPH off by default (``--xsph 0``: sphkit has no XSPH; the example's scheme uses ε = 0.5);
  with ε = 0 the XSPH equation is replaced by one that only copies v into the position rate,
  so no extra neighbour work is done;
* adaptive Δt = cfl·min(h / max_ij(c0 + |h v_ij·x_ij| / r²), √(h/|a|max)) with ``--cfl``
  (default 0.25, sphkit's integrator.cfl = force_factor), no start-up damping
  (``--n-damp 0``), landing exactly on ``--t-end``. A fixed step: ``--timestep DT
  --no-adaptive-timestep``.

``--dump-state PATH`` saves the final state and the rates evaluated at it (``.npz``), which
``compare_pysph.py`` feeds to sphkit's compiled passes to compare the rates themselves.

At the end it prints one JSON line on stdout (everything else PySPH prints goes to stderr):
front position (x of the rightmost fluid particle with y < 3dx), steps, particle counts,
set-up and solve wall seconds. OpenMP: ``--openmp`` with OMP_NUM_THREADS.

    python benchmarks/pysph_dam_break.py --dx 0.02 --t-end 0.45 --openmp -q --disable-output -d /tmp/pysph_db
"""

import json
import math
import sys
import time
from contextlib import redirect_stdout

import numpy as np

from compyle.config import get_config
from pysph.base.kernels import WendlandQuintic
from pysph.base.utils import get_particle_array
from pysph.solver.application import Application
from pysph.sph.basic_equations import XSPHCorrection
from pysph.sph.equation import Equation
from pysph.sph.integrator import PECIntegrator
from pysph.sph.scheme import WCSPHScheme

G = 9.81
RHO0 = 1000.0
GAMMA = 7.0
ALPHA = 0.1
COLUMN = (1.0, 2.0)  # width, height [m]
TANK = (4.0, 4.0)  # width, height [m]
C0 = 10.0 * math.sqrt(2.0 * G * COLUMN[1])  # 62.64 m/s, the example's co (= sphkit c0 'auto')


class VelocityAsPositionRate(Equation):
    """ax = u (XSPH with ε = 0, without its neighbour loop)."""

    def post_loop(self, d_idx, d_ax, d_ay, d_az, d_u, d_v, d_w):
        d_ax[d_idx] = d_u[d_idx]
        d_ay[d_idx] = d_v[d_idx]
        d_az[d_idx] = d_w[d_idx]


def fill_rectangle(x0, y0, width, height, dx):
    """sphkit.geometry.lattice.fill_rectangle: sites at (i + ½)dx."""
    nx, ny = int(round(width / dx)), int(round(height / dx))
    xs = x0 + (np.arange(nx) + 0.5) * dx
    ys = y0 + (np.arange(ny) + 0.5) * dx
    X, Y = np.meshgrid(xs, ys, indexing="xy")
    return X.ravel(), Y.ravel()


def tank_walls(width, height, n_layers, dx):
    """sphkit.geometry.lattice.tank_walls for layers at (k + ½)dx with spacing dx."""
    xs, ys = [], []
    for k in range(n_layers):
        d, s = (0.5 + k) * dx, dx
        nb = int(round((width + 2 * d) / s))
        bx = -d + np.arange(nb + 1) * s
        ny = int(np.ceil((height + d) / s - 1e-9))
        sy = -d + np.arange(1, ny) * s
        sy = sy[sy < height - 1e-9 * s]
        xs.append(np.concatenate([bx, np.full(sy.size, -d), np.full(sy.size, width + d)]))
        ys.append(np.concatenate([np.full(bx.size, -d), sy, sy]))
    return np.concatenate(xs), np.concatenate(ys)


def tait_density(p):
    B = RHO0 * C0 * C0 / GAMMA
    return RHO0 * (p / B + 1.0) ** (1.0 / GAMMA)


class DamBreak2D(Application):
    def add_user_options(self, group):
        group.add_argument("--dx", type=float, default=0.02, help="particle spacing [m]")
        group.add_argument("--hdx", type=float, default=1.3, help="h = hdx * dx")
        group.add_argument("--t-end", type=float, default=0.45, dest="t_end", help="physical end time [s]")
        group.add_argument("--xsph", type=float, default=0.0, help="XSPH epsilon (example: 0.5; sphkit: none)")
        group.add_argument("--uniform-density", action="store_true",
                           help="start at ρ = ρ0 (the example) instead of hydrostatic (sphkit)")
        group.add_argument("--dump-state", default="", dest="dump_state",
                           help="after the run, evaluate the rates once more at the final state "
                                "and save state and rates (.npz) here, for a rates comparison")

    def consume_user_options(self):
        o = self.options
        self.dx = o.dx
        self.hdx = o.hdx
        self.h = o.hdx * o.dx
        self.m = RHO0 * o.dx ** 2
        # sphkit 'layers: auto' = ceil(support / dx), support = 2h for Wendland C2
        self.n_layers = int(math.ceil(2.0 * self.h / o.dx - 1e-9))

    def create_scheme(self):
        return WCSPHScheme(["fluid"], ["boundary"], dim=2, rho0=RHO0, c0=C0, h0=0.026, hdx=1.3,
                           gy=-G, alpha=ALPHA, beta=0.0, gamma=GAMMA, hg_correction=True,
                           update_h=False, tensile_correction=False)

    def configure_scheme(self):
        self.scheme.configure(h0=self.h, hdx=self.hdx)
        self.scheme.configure_solver(
            kernel=WendlandQuintic(dim=2), integrator_cls=PECIntegrator, tf=self.options.t_end,
            dt=0.25 * self.h / C0, cfl=0.25, adaptive_timestep=True, n_damp=0, fixed_h=True,
            pfreq=10**9, output_at_times=[],
        )

    def create_equations(self):
        eqns = self.scheme.get_equations()
        eps = self.options.xsph
        for group in eqns:
            for i, eq in enumerate(group.equations):
                if isinstance(eq, XSPHCorrection):
                    if eps == 0.0:
                        group.equations[i] = VelocityAsPositionRate(dest=eq.dest, sources=None)
                    else:
                        eq.eps = eps
        return eqns

    def create_particles(self):
        dx, H = self.dx, COLUMN[1]
        xf, yf = fill_rectangle(0.0, 0.0, COLUMN[0], COLUMN[1], dx)
        xw, yw = tank_walls(TANK[0], TANK[1], self.n_layers, dx)
        if self.options.uniform_density:
            rf, rw = np.full(xf.size, RHO0), np.full(xw.size, RHO0)
        else:
            rf = tait_density(RHO0 * G * np.clip(H - yf, 0.0, None))
            rw = tait_density(RHO0 * G * np.where(xw < COLUMN[0], np.clip(H - yw, 0.0, None), 0.0))
        fluid = get_particle_array(name="fluid", x=xf, y=yf, h=self.h, m=self.m, rho=rf)
        boundary = get_particle_array(name="boundary", x=xw, y=yw, h=self.h, m=self.m, rho=rw)
        self.scheme.setup_properties([fluid, boundary])
        return [fluid, boundary]


def main(argv=None):
    app = DamBreak2D()
    with redirect_stdout(sys.stderr):
        t0 = time.perf_counter()
        app.setup(argv)
        setup_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        app.solve()
        solve_s = time.perf_counter() - t0
    if app.options.dump_state:
        with redirect_stdout(sys.stderr):
            # the rates at the final state (au, av, arho; ax = u without XSPH)
            app.solver.integrator.compute_accelerations()
        np.savez(app.options.dump_state, t=app.solver.t, **{
            f"{pa.name}_{k}": pa.get(k).copy() for pa in app.particles
            for k in ("x", "y", "u", "v", "rho", "p", "au", "av", "arho")})
    fluid = [pa for pa in app.particles if pa.name == "fluid"][0]
    boundary = [pa for pa in app.particles if pa.name == "boundary"][0]
    x, y = fluid.get("x"), fluid.get("y")
    floor = y < 3.0 * app.dx
    solver = app.solver
    out = {
        "code": "pysph",
        "t_end": float(solver.t),
        "front": float(x[floor].max()) if floor.any() else float("nan"),
        "x_max": float(x.max()),
        "steps": int(solver.count),
        "rate_evaluations": int(solver.count) + 1,  # + the initial acceleration of the PEC
        "solve_seconds": solve_s,
        "setup_seconds": setup_s,
        "fluid_particles": int(fluid.get_number_of_particles()),
        "particles": int(fluid.get_number_of_particles() + boundary.get_number_of_particles()),
        "dx": app.dx, "h": app.h, "mass": app.m, "c0": C0, "wall_layers": app.n_layers,
        "cfl": float(solver.cfl), "xsph": app.options.xsph,
        "openmp": bool(get_config().use_openmp),
        "rho_min": float(fluid.get("rho").min()), "rho_max": float(fluid.get("rho").max()),
    }
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
