"""Peak memory of a 1 M-particle 2-D scene (issue: performance, target ≤ 1 GB RSS).

    /usr/bin/time -v python benchmarks/memory_1m.py      # "Maximum resident set size"
    python benchmarks/memory_1m.py                        # prints ru_maxrss itself

Dam break with dx = 1/708 (about 1.0 M fluid particles), 3 steps of the predictor–corrector
and one output frame, so every array of a run (state, integrator copies, reorder scratch,
cell list, writer buffers) is live at once.
"""

from __future__ import annotations

import resource
import sys
import tempfile
import time

from sphkit.config import load_config
from sphkit.engine import Simulation

inv_dx = int(sys.argv[1]) if len(sys.argv) > 1 else 708
with tempfile.TemporaryDirectory() as tmp:
    dx = 1.0 / inv_dx
    cfg = load_config("configs/dam_break.yaml", [f"case.dx={dx!r}", "corrector.kind=none", "diffusion.kind=none",
                                                 "integrator.dt=1e-5", "integrator.t_end=3e-5", "output.every=3e-5",
                                                 f"output.path={tmp}/m.nc", "run.progress=false"])
    t = time.perf_counter()
    sim = Simulation(cfg)
    s = sim.run(progress=False, log=lambda m: None)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"particles {s['particles']} ({s['fluid_particles']} fluid), steps {s['steps']}, "
          f"peak RSS {rss:.0f} MiB, {rss * 1024 * 1024 / s['particles']:.0f} B/particle (incl. interpreter, numba), "
          f"wall {time.perf_counter() - t:.1f} s")
