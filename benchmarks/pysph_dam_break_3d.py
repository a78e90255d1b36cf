"""PySPH 3-D dam break on sphkit's ``dam_break_3d`` particles (run in PySPH's venv).

The 3-D version of ``pysph_dam_break.py`` (see its docstring for what is changed from PySPH's
examples and why): PySPH 1.0b2 WCSPHScheme with solid particles, dim = 3, gravity −z,
WendlandQuintic(dim=3) = Wendland C2 in 3-D (21/(16π h³)), PECIntegrator + WCSPHStep, Tait
γ = 7, c0 = 10√(2gH) (sphkit's ``c0: auto``), α = 0.1, β = 0, Hughes–Graham wall clamp
(``hg_correction``: p_w = p(max(ρ_w, ρ0)), the integrated ρ_w unclamped), constant h =
hdx·dx, mass ρ0 dx³, XSPH off (``--xsph 0``), adaptive Δt with ``--cfl``, no damping.

Particles are sphkit's (``sphkit.physics.cases.DamBreak3D`` with ``boundary.layers: auto``,
re-implemented here because sphkit is not installed in PySPH's venv; compare_pysph.py checks
that the positions agree to 1e-9 dx in its rates comparison):

* fluid: the column [a, b, H] at (0, y0, 0), y0 = round((Ly − b)/(2dx))·dx, lattice sites
  at (i + ½)dx (``sphkit.geometry.lattice.fill_box``);
* walls: n = ⌈2h/dx⌉ layers at (k + ½)dx behind the faces x = 0, x = Lx, y = 0, y = Ly and
  the floor z = 0 of the open box [Lx, Ly, Lz], edges and corners filled by the same lattice
  (``sphkit.geometry.lattice.box_walls``);
* hydrostatic start: ρ = ρ0 (p/B + 1)^(1/γ), p = ρ0 g (H − z) in the column and in the wall
  particles beside and under it (x < a and y within the column's breadth, or any y behind a
  side wall the column touches), ρ0 elsewhere.

Output: one JSON line on stdout (front = x of the rightmost fluid particle with z < 3dx,
steps, particle counts, set-up and solve seconds). ``--dump-state PATH`` saves the final state
and the rates at it (.npz). OpenMP: ``--openmp`` with OMP_NUM_THREADS.

    python benchmarks/pysph_dam_break_3d.py --dx 0.00625 --t-end 0.1 --openmp -q --disable-output -d /tmp/pysph_db3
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
from pysph.sph.integrator import PECIntegrator
from pysph.sph.scheme import WCSPHScheme

from pysph_dam_break import ALPHA, GAMMA, RHO0, G, VelocityAsPositionRate

COLUMN = (0.1, 0.1, 0.2)  # width x, breadth y, height z [m] (sphkit dam_break_3d defaults)
TANK = (0.4, 0.1, 0.3)  # length x, breadth y, height z [m]
C0 = 10.0 * math.sqrt(2.0 * G * COLUMN[2])  # 19.81 m/s, sphkit c0: auto (c0_factor 10)


def fill_box(lo, size, dx):
    """sphkit.geometry.lattice.fill_box: sites lo + (i + ½)dx, x fastest."""
    counts = [int(round(size[a] / dx)) for a in range(3)]
    xs, ys, zs = (lo[a] + (np.arange(counts[a]) + 0.5) * dx for a in range(3))
    Z, Y, X = np.meshgrid(zs, ys, xs, indexing="ij")
    return X.ravel(), Y.ravel(), Z.ravel()


def box_walls(size, n_layers, dx):
    """sphkit.geometry.lattice.box_walls for layers at (k + ½)dx with spacing dx."""
    Lx, Ly, Lz = size
    xs, ys, zs = [], [], []
    for k in range(n_layers):
        d, s = (0.5 + k) * dx, dx
        ax = -d + np.arange(int(round((Lx + 2 * d) / s)) + 1) * s
        ay = -d + np.arange(int(round((Ly + 2 * d) / s)) + 1) * s
        nz = int(np.ceil((Lz + d) / s - 1e-9))
        az = -d + np.arange(1, nz) * s
        az = az[az < Lz - 1e-9 * s]
        Y, X = np.meshgrid(ay, ax, indexing="ij")
        parts = [(X.ravel(), Y.ravel(), np.full(X.size, -d))]
        Z, Y = np.meshgrid(az, ay, indexing="ij")
        for xw in (-d, Lx + d):
            parts.append((np.full(Y.size, xw), Y.ravel(), Z.ravel()))
        Z, X = np.meshgrid(az, ax[1:-1], indexing="ij")
        for yw in (-d, Ly + d):
            parts.append((X.ravel(), np.full(X.size, yw), Z.ravel()))
        for px, py, pz in parts:
            xs.append(px)
            ys.append(py)
            zs.append(pz)
    return np.concatenate(xs), np.concatenate(ys), np.concatenate(zs)


class DamBreak3D(Application):
    def add_user_options(self, group):
        group.add_argument("--dx", type=float, default=0.00625, help="particle spacing [m]")
        group.add_argument("--hdx", type=float, default=1.3, help="h = hdx * dx")
        group.add_argument("--t-end", type=float, default=0.1, dest="t_end", help="physical end time [s]")
        group.add_argument("--xsph", type=float, default=0.0, help="XSPH epsilon (sphkit: none)")
        group.add_argument("--dump-state", default="", dest="dump_state",
                           help="after the run, evaluate the rates once more at the final state "
                                "and save state and rates (.npz) here, for a rates comparison")

    def consume_user_options(self):
        o = self.options
        self.dx = o.dx
        self.hdx = o.hdx
        self.h = o.hdx * o.dx
        self.m = RHO0 * o.dx ** 3
        self.c0 = C0
        # sphkit 'layers: auto' = ceil(support / dx), support = 2h for Wendland C2
        self.n_layers = int(math.ceil(2.0 * self.h / o.dx - 1e-9))

    def create_scheme(self):
        return WCSPHScheme(["fluid"], ["boundary"], dim=3, rho0=RHO0, c0=C0, h0=0.008, hdx=1.3,
                           gz=-G, alpha=ALPHA, beta=0.0, gamma=GAMMA, hg_correction=True,
                           update_h=False, tensile_correction=False)

    def configure_scheme(self):
        self.scheme.configure(h0=self.h, hdx=self.hdx)
        self.scheme.configure_solver(
            kernel=WendlandQuintic(dim=3), integrator_cls=PECIntegrator, tf=self.options.t_end,
            dt=0.25 * self.h / self.c0, cfl=0.25, adaptive_timestep=True, n_damp=0, fixed_h=True,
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

    def tait_density(self, p):
        B = RHO0 * self.c0 * self.c0 / GAMMA
        return RHO0 * (p / B + 1.0) ** (1.0 / GAMMA)

    def create_particles(self):
        dx = self.dx
        a, b, H = COLUMN
        Lx, Ly, Lz = TANK
        y0 = round(0.5 * (Ly - b) / dx) * dx
        xf, yf, zf = fill_box((0.0, y0, 0.0), COLUMN, dx)
        xw, yw, zw = box_walls(TANK, self.n_layers, dx)
        tol = 1e-9 * dx
        y_lo = -math.inf if y0 <= tol else y0
        y_hi = math.inf if y0 + b >= Ly - tol else y0 + b
        beside = (xw < a) & (yw >= y_lo) & (yw <= y_hi)
        rf = self.tait_density(RHO0 * G * np.clip(H - zf, 0.0, None))
        rw = self.tait_density(RHO0 * G * np.where(beside, np.clip(H - zw, 0.0, None), 0.0))
        fluid = get_particle_array(name="fluid", x=xf, y=yf, z=zf, h=self.h, m=self.m, rho=rf)
        boundary = get_particle_array(name="boundary", x=xw, y=yw, z=zw, h=self.h, m=self.m, rho=rw)
        self.scheme.setup_properties([fluid, boundary])
        return [fluid, boundary]


def main(argv=None):
    app = DamBreak3D()
    with redirect_stdout(sys.stderr):
        t0 = time.perf_counter()
        app.setup(argv)
        setup_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        app.solve()
        solve_s = time.perf_counter() - t0
    if app.options.dump_state:
        with redirect_stdout(sys.stderr):
            app.solver.integrator.compute_accelerations()
        np.savez(app.options.dump_state, t=app.solver.t, **{
            f"{pa.name}_{k}": pa.get(k).copy() for pa in app.particles
            for k in ("x", "y", "z", "u", "v", "w", "rho", "p", "au", "av", "aw", "arho")})
    fluid = [pa for pa in app.particles if pa.name == "fluid"][0]
    boundary = [pa for pa in app.particles if pa.name == "boundary"][0]
    x, z = fluid.get("x"), fluid.get("z")
    floor = z < 3.0 * app.dx
    solver = app.solver
    out = {
        "code": "pysph",
        "dim": 3,
        "t_end": float(solver.t),
        "front": float(x[floor].max()) if floor.any() else float("nan"),
        "x_max": float(x.max()),
        "steps": int(solver.count),
        "rate_evaluations": int(solver.count) + 1,  # + the initial acceleration of the PEC
        "solve_seconds": solve_s,
        "setup_seconds": setup_s,
        "fluid_particles": int(fluid.get_number_of_particles()),
        "particles": int(fluid.get_number_of_particles() + boundary.get_number_of_particles()),
        "dx": app.dx, "h": app.h, "mass": app.m, "c0": app.c0, "wall_layers": app.n_layers,
        "cfl": float(solver.cfl), "xsph": app.options.xsph,
        "openmp": bool(get_config().use_openmp),
        "rho_min": float(fluid.get("rho").min()), "rho_max": float(fluid.get("rho").max()),
    }
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
