"""What bbr-dem's two YADE drivers (bbr_yade_driver.py, bbr_yade_failure.py) set up alike: the
files they read, YADE's import, the balls of balls.csv and the bonded-particle law.

bbr-dem writes this file into the run directory beside the driver, so `import bbr_yade_common`
finds it there (the driver's folder is first on sys.path).
"""

import os
import sys

# Exit status when the YADE library cannot be imported (the Rust side says how to install it).
EXIT_NO_YADE = 4


def read_csv(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
        rows = [line.rstrip("\n").split(",") for line in f if line.strip()]
    return header, rows


def import_yade():
    lib = os.environ.get("BBR_YADE_LIB", "/usr/lib/x86_64-linux-gnu/yade-double/py")
    sys.path.insert(1, lib)
    try:
        import yade  # noqa: F401
        from yade import utils
        from yade.minieigenHP import Vector3
    except ImportError as e:
        sys.stderr.write("bbr-yade: cannot import YADE from %s: %s\n" % (lib, e))
        sys.exit(EXIT_NO_YADE)
    return yade, utils, Vector3


def add_balls(O, W, utils, Vector3, balls, central, fragile):
    """The balls of balls.csv (id, x, y, z, r, m, inertia, blockedDOFs), in id order, of one
    CohFrictMat whose young/poisson are unused (every interaction's stiffness is set directly).
    Returns each ball's radius and blocked DOFs."""
    mat = O.materials.append(
        W.CohFrictMat(
            young=1.0,
            poisson=1.0,
            frictionAngle=0.0,
            isCohesive=True,
            fragile=fragile,
            momentRotationLaw=not central,
        )
    )
    radius = [0.0] * len(balls)
    blocked = [""] * len(balls)
    for k, row in enumerate(balls):
        bid = int(row[0])
        if bid != k:
            raise ValueError("balls.csv row %d has id %d (ids must be 0..n-1 in order)" % (k, bid))
        x, y, z, r, m, inertia = (float(v) for v in row[1:7])
        b = utils.sphere((x, y, z), r, material=mat)
        got = O.bodies.append(b)
        if got != k:
            raise RuntimeError("YADE gave body id %d to ball %d" % (got, k))
        b.state.mass = m
        b.state.inertia = Vector3(inertia, inertia, inertia)
        b.state.blockedDOFs = row[7]
        radius[k] = r
        blocked[k] = row[7]
    return radius, blocked


def bonded_loop(W):
    """The law (CohFrict with its moment law, total form) and the InteractionLoop whose functors
    also serve utils.createInteraction."""
    law = W.Law2_ScGeom6D_CohFrictPhys_CohesionMoment(useIncrementalForm=False, always_use_moment_law=False)
    loop = W.InteractionLoop(
        [W.Ig2_Sphere_Sphere_ScGeom6D()],
        [W.Ip2_CohFrictMat_CohFrictMat_CohFrictPhys()],
        [law],
    )
    return law, loop
