"""bbr-dem's ESyS-Particle driver: runs the exact bonded beam bbr-dem exported into a run directory.

Usage: mpirun -np (W+1) esysparticle bbr_esys_driver.py   (in the run directory; rank 0 runs this
script, ranks 1..W are ESyS's workers)

Reads (written by src/engine/esys/export.rs, numbers as shortest round-trip decimals):
  settings.json  model, counts, workers, time step, damping, tolerance, max_steps, check_interval,
                 walls (supports, pins, load), load per ball, deflection ids
  balls.csv      id,x_m,y_m,z_m,radius_m,mass_kg,tag   (tag bits: 1 z-support, 2 x-pin, 4 y-pin,
                 8 loaded)
  bonds.csv      bond,i,j,group        (group: row of groups.csv)
  groups.csv     group,normal_k,shear_k,torsion_k,bending_k   (ESyS's own inputs, scaling off)
  start.csv      id,ux_m,uy_m,uz_m   (only for a warm start, settings.json's warm_start: the
                 central lattice)
Writes (repr floats), then status.json last:
  displacements.csv  id,ux_m,uy_m,uz_m,rx_rad,ry_rad,rz_rad   (current - initial position; the
                     rotation vector of the current orientation quaternion)
  status.json        outcome, converged, steps, residual, wall force, times, history (ESyS's
                     midspan deflection) and support_history (the mean u_z of the two support
                     rows at the same steps, the settlement bbr-dem removes from both)
                     and for a warm start start_residual (the first step's unbalanced force on
                     the free components at the start, from the velocities it left)
Prints "bbr-esys progress step=... residual=... deflection_m=..." lines on stdout.

Why it is built this way (docs/ENGINES.md): ESyS has no per-component fixity and no per-particle
force, so supports and pins are normal-only soft bonded walls, and the load is the same kind of
spring to a wall moved far away (kept at its distance as the beam moves: the load is exact to the
last check's motion); a Python exception would leave mpirun hanging, so every exception ends the
whole job with a non-zero exit status after printing its traceback.
"""

import json
import math
import os
import sys
import time
import traceback

START = time.time()
EXIT_EXCEPTION = 3
EXIT_NO_ESYS = 4
WINDOW_E_FOLDS = 5.0
# A run stops (outcome "verlet-exceeded") when a ball has moved this share of the Verlet distance.
VERLET_SHARE = 0.45


def say(kind, **fields):
    parts = " ".join("%s=%s" % (k, v) for k, v in fields.items())
    print("bbr-esys %s %s" % (kind, parts), flush=True)


def fmt(x):
    return repr(float(x))


def read_csv(path):
    with open(path) as f:
        lines = [ln.strip() for ln in f if ln.strip()]
    return lines[0].split(","), [ln.split(",") for ln in lines[1:]]


def finite_or_none(x):
    return float(x) if math.isfinite(x) else None


def quat_rotation_vector(q):
    """Rotation vector (axis * angle) of the unit quaternion q = (w, x, y, z)."""
    w, x, y, z = q
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s == 0.0:
        return (0.0, 0.0, 0.0)
    angle = 2.0 * math.atan2(s, w)
    return (x / s * angle, y / s * angle, z / s * angle)


def main(run_dir):
    settings = json.load(open(os.path.join(run_dir, "settings.json")))
    try:
        from esys.lsm import (LsmMpi, RotSphere, NRotSphere, RotBondPrms, NRotShortBondPrms,
                              NRotSoftBondedWallPrms, LinDampingPrms, RotDampingPrms,
                              InteractionVectorFieldSaverPrms)
        from esys.lsm.util import Vec3, BoundingBox
        from esys.lsm.geometry import TaggedIdConnection
    except ImportError:
        traceback.print_exc()
        sys.stderr.flush()
        os._exit(EXIT_NO_ESYS)

    central = settings["model"] == "central"
    workers = settings["workers"]
    sim = LsmMpi(numWorkerProcesses=workers, mpiDimList=[workers, 1, 1])
    sim.setVerbosity(False)
    kind = "NRotSphere" if central else "RotSphere"
    sim.initNeighbourSearch(particleType=kind, gridSpacing=settings["grid_spacing_m"],
                            verletDist=settings["verlet_distance_m"])
    lo, hi = settings["domain_min_m"], settings["domain_max_m"]
    sim.setSpatialDomain(BoundingBox(Vec3(*lo), Vec3(*hi)))
    sim.setTimeStepSize(settings["dt_s"])
    sim.setNumTimeSteps(settings["max_steps"] + 2)

    _, balls = read_csv(os.path.join(run_dir, "balls.csv"))
    if len(balls) != settings["particles"]:
        raise ValueError("balls.csv has %d rows, settings.json says %d"
                         % (len(balls), settings["particles"]))
    Sphere = NRotSphere if central else RotSphere
    particles = []
    for k, row in enumerate(balls):
        pid = int(row[0])
        if pid != k:
            raise ValueError("balls.csv row %d has id %d" % (k + 1, pid))
        x, y, z, r, m = (float(v) for v in row[1:6])
        p = Sphere(id=pid, posn=Vec3(x, y, z), radius=r, mass=m)
        p.setTag(int(row[6]))
        particles.append(p)
    sim.createParticles(particles)

    _, bonds = read_csv(os.path.join(run_dir, "bonds.csv"))
    if len(bonds) != settings["bonds"]:
        raise ValueError("bonds.csv has %d rows, settings.json says %d"
                         % (len(bonds), settings["bonds"]))
    # The connections must exist before their interaction groups (a group made first bonds
    # nothing, measured).
    sim.createConnections([TaggedIdConnection(int(b[1]), int(b[2]), int(b[3])) for b in bonds])

    _, groups = read_csv(os.path.join(run_dir, "groups.csv"))
    for row in groups:
        g = int(row[0])
        kn, ks, kt, kb = (float(v) for v in row[1:5])
        name = "bonds%d" % g
        if central:
            sim.createInteractionGroup(NRotShortBondPrms(
                name=name, normalK=kn, breakDistance=1e100, tag=g))
        else:
            sim.createInteractionGroup(RotBondPrms(
                name=name, normalK=kn, shearK=ks, torsionK=kt, bendingK=kb,
                normalBrkForce=1e100, shearBrkForce=1e100, torsionBrkForce=1e100,
                bendingBrkForce=1e100, tag=g, scaling=False))
    # Walls: supports and pins (normal-only springs holding one component), and the load.
    for w in settings["walls"]:
        sim.createWall(name=w["name"], posn=Vec3(*w["point_m"]), normal=Vec3(*w["normal"]))
        sim.createInteractionGroup(NRotSoftBondedWallPrms(
            name=w["name"] + "_bond", wallName=w["name"], normalK=w["stiffness_n_per_m"],
            shearK=0.0, particleTag=w["tag"], tagMask=w["tag"], scaling=False))

    def add_damping():
        sim.createInteractionGroup(LinDampingPrms(
            name="damping", viscosity=settings["viscosity_per_s"], maxIterations=100))
        if not central:
            sim.createInteractionGroup(RotDampingPrms(
                name="rot_damping", viscosity=settings["viscosity_per_s"], maxIterations=100))

    # A kinetic start (settings.json's kinetic_start) runs undamped to the first peak of the
    # kinetic energy and turns the damping on there, after setting every velocity to zero.
    kinetic = settings.get("kinetic_start", False)
    if not kinetic:
        add_damping()

    load = settings["load"]
    say("phase", name="setup", particles=len(particles), bonds=len(bonds),
        elapsed_s="%.3f" % (time.time() - START))
    setup_s = time.time() - START

    status = {
        "format": 1,
        "esys_version": str(sim.getLsmVersion()) if hasattr(sim, "getLsmVersion") else "",
        "particles": len(particles),
        "bonds": len(bonds),
        "workers": workers,
        "dt_s": settings["dt_s"],
        "steps": 0,
        "residual": None,
        "history": [],
        "support_history": [],
        "residual_history": [],
    }
    tol = settings["tolerance"]
    max_steps = settings["max_steps"]
    check_interval = settings["check_interval"]
    visc = settings["viscosity_per_s"]
    decay_rate = settings["decay_rate_per_s"]
    load_n = load["total_force_n"]
    load_ids = load["ids"]
    deflection_ids = settings["deflection_ids"]
    # The wall goes below the balls for a downward load, above them for an upward one.
    distance = math.copysign(load["wall_distance_m"], load_n)
    wall_moved = 0.0

    def state():
        """Displacements and rotations of every ball, and the relative force residual (m a plus
        the damping's share; measured to stall near 1e-4 at any dt: reported, not the stop)."""
        plist = sim.getParticleList()
        plist.sort(key=lambda p: p.getId())
        s = 0.0
        disp = []
        for p in plist:
            u = p.getPosn() - p.getInitialPosn()
            if central:
                # NRotSphere.getLinearAcceleration() segfaults in 2.3.5 (measured): no force
                # residual for the central lattice.
                rot = (0.0, 0.0, 0.0)
            else:
                m = p.getMass()
                a = p.getLinearAcceleration()
                v = p.getLinearVelocity()
                s += sum((m * (a[c] + visc * v[c])) ** 2 for c in range(3))
                r = p.getRadius()
                inertia = 0.4 * m * r * r
                al = p.getAngularAcceleration()
                om = p.getAngularVelocity()
                s += sum((inertia * (al[c] + visc * om[c]) / r) ** 2 for c in range(3))
                rot = quat_rotation_vector(p.getOrientation().toTuple())
            disp.append((p.getId(), u[0], u[1], u[2], rot[0], rot[1], rot[2]))
        return disp, (float("nan") if central else math.sqrt(s) / abs(load_n))

    # The window of the distance to rest: WINDOW_E_FOLDS e-folding times of the first mode's
    # estimated decay, so the noise of ESyS's acos-based angles (~2e-8 rad) is not amplified by a
    # short interval, and a true decay slower than the estimate (measured: the 40 x 5 x 4 row
    # stopped 2e-5 short with one e-folding) still shows in the change.
    window = max(1, int(math.ceil(WINDOW_E_FOLDS / (decay_rate * settings["dt_s"]))))
    snapshots = []

    def distance_to_rest(disp, steps_now):
        """Estimate of the remaining relative error of the displacements: their largest change
        since the snapshot one window ago over the largest displacement, over the share of the
        remaining error an exponential decay at the first mode's rate removes in that time."""
        snapshots.append((steps_now, [row[1:4] for row in disp]))
        while len(snapshots) > 1 and steps_now - snapshots[1][0] >= window:
            snapshots.pop(0)
        then, old = snapshots[0]
        if steps_now - then < window:
            return float("inf")
        change = max(max(abs(a[c] - b[c - 1]) for c in (1, 2, 3)) for a, b in zip(disp, old))
        size = max(max(abs(a[c]) for c in (1, 2, 3)) for a in disp)
        if not (size > 0.0):
            return float("inf")
        gone = 1.0 - math.exp(-decay_rate * (steps_now - then) * settings["dt_s"])
        return change / size / gone

    def deflection(disp):
        return -sum(disp[k][3] for k in deflection_ids) / len(deflection_ids)

    def mean_load_uz(disp):
        return sum(disp[k][3] for k in load_ids) / len(load_ids)

    support_rows = (settings.get("support_left_ids", []), settings.get("support_right_ids", []))

    def settlement(disp, ids):
        """Mean u_z of a support row (0 for none), as bbr-dem's remove_support_motion takes it."""
        return sum(disp[k][3] for k in ids) / max(1, len(ids))

    outcome = "not-converged"
    run_start = time.time()
    steps = 0
    res = float("inf")
    # Step 1 with the load wall in place (its group bonds the tagged balls), then pull it away.
    # Every ball is at rest at its initial position then, so nothing moves in this step.
    sim.runTimeStep()
    steps = 1
    start = read_start(run_dir, len(balls)) if settings.get("warm_start", False) else None
    # The load wall goes to its distance from the loaded balls' mean position: at the start's.
    start_uz = sum(start[k][2] for k in load_ids) / len(load_ids) if start else 0.0
    sim.moveWallBy("load", Vec3(0.0, 0.0, start_uz - distance))
    wall_moved = start_uz - distance
    force_res = float("inf")
    if start is not None:
        # The bonds and walls exist (made on the undeformed geometry, their rest state the
        # lattice's): the balls move to the start, at rest, and one step there gives ESyS's own
        # unbalanced force at the start from the velocities it leaves (its LinDamping solves
        # v1 = dt (F - c m v1) / m from rest, so F = m v1 (1 + c dt) / dt).
        for k, row in enumerate(balls):
            x = [float(v) for v in row[1:4]]
            sim.moveParticleTo(k, Vec3(x[0] + start[k][0], x[1] + start[k][1], x[2] + start[k][2]))
        sim.runTimeStep()
        steps = 2
        status["start_residual"] = finite_or_none(start_residual(
            sim, balls, settings["dt_s"], visc, abs(load_n) / math.sqrt(len(load_ids))))
        say("phase", name="warm-start", start_residual=fmt(status["start_residual"] or float("nan")),
            elapsed_s="%.3f" % (time.time() - START))
    disp = None
    if kinetic:
        steps, moved = kinetic_phase(sim, settings, balls, central, steps, Vec3)
        if moved is None:
            add_damping()
            status["kinetic_reset_step"] = steps
            say("phase", name="kinetic-reset", step=steps,
                elapsed_s="%.3f" % (time.time() - START))
        else:
            # As the checks below: stop before ESyS's rebuild drops the bonded walls.
            disp, force_res = state()
            status["largest_displacement_m"] = moved
            outcome = "verlet-exceeded"
    while disp is None or outcome == "not-converged" and steps < max_steps:
        n = min(check_interval, max_steps - steps)
        for _ in range(n):
            sim.runTimeStep()
        steps += n
        disp, force_res = state()
        res = distance_to_rest(disp, steps)
        d = deflection(disp)
        # Keep the load wall at its distance from the loaded balls' mean position.
        target = mean_load_uz(disp) - distance
        sim.moveWallBy("load", Vec3(0.0, 0.0, target - wall_moved))
        wall_moved = target
        status["history"].append([steps, finite_or_none(d)])
        status["support_history"].append(
            [steps] + [finite_or_none(settlement(disp, ids)) for ids in support_rows])
        status["residual_history"].append([steps, finite_or_none(res)])
        say("progress", step=steps, max_steps=max_steps, residual=fmt(res), deflection_m=fmt(d),
            force_residual=fmt(force_res),
            elapsed_s="%.3f" % (time.time() - START))
        if not (math.isfinite(d) and (central or math.isfinite(force_res))):
            outcome = "non-finite"
            break
        moved = max(math.sqrt(row[1] ** 2 + row[2] ** 2 + row[3] ** 2) for row in disp)
        if moved > VERLET_SHARE * settings["verlet_distance_m"]:
            # ESyS would rebuild its neighbour table at half the Verlet distance, dropping the
            # bonded wall interactions (supports and load): stop before it does.
            status["largest_displacement_m"] = moved
            outcome = "verlet-exceeded"
            break
        if res <= tol:
            outcome = "converged"
            break
    relax_s = time.time() - run_start

    wall_force = sim.getWallForce("load")
    with open(os.path.join(run_dir, "displacements.csv"), "w") as f:
        f.write("id,ux_m,uy_m,uz_m,rx_rad,ry_rad,rz_rad\n")
        for row in disp:
            f.write("%d,%s\n" % (row[0], ",".join(fmt(v) for v in row[1:])))
    status.update({
        "outcome": outcome,
        "converged": outcome == "converged",
        "steps": steps,
        "residual": finite_or_none(res),
        "force_residual": finite_or_none(force_res),
        "load_wall_force_n": [float(wall_force[0]), float(wall_force[1]), float(wall_force[2])],
        "setup_time_s": setup_s,
        "relax_time_s": relax_s,
        "wall_time_s": time.time() - START,
    })
    sim.exit()
    tmp = os.path.join(run_dir, "status.json.tmp")
    with open(tmp, "w") as f:
        json.dump(status, f)
    os.replace(tmp, os.path.join(run_dir, "status.json"))


def kinetic_energy(sim, central):
    """Total kinetic energy of the balls (J), rotations included (ESyS's sphere, I = 0.4 m r^2),
    and the largest distance a ball has moved from its initial position (m)."""
    e = 0.0
    moved = 0.0
    for p in sim.getParticleList():
        u = p.getPosn() - p.getInitialPosn()
        moved = max(moved, math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]))
        m = p.getMass()
        v = p.getLinearVelocity()
        e += m * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        if not central:
            r = p.getRadius()
            w = p.getAngularVelocity()
            e += 0.4 * m * r * r * (w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    return 0.5 * e, moved


def kinetic_phase(sim, settings, balls, central, steps, Vec3):
    """Runs undamped from rest, reading the kinetic energy every kinetic_interval steps, to its
    first peak (the vertex of the parabola through the last three readings, stepped to when it
    falls within the next interval; or the first reading below the one before), sets every
    velocity to zero there and returns the step count. Under the step load the beam starts in
    its first mode's static shape times (1 - cos omega_1 t): at the energy's peak that mode is at
    its static answer, and stopping every ball there leaves what the higher modes carried.
    Gives up the search (and stops the balls) after kinetic_max_steps. Returns the step count
    and, when a ball moved past VERLET_SHARE of the Verlet distance, how far (else None)."""
    h = settings["kinetic_interval"]
    limit = min(steps + settings["kinetic_max_steps"], settings["max_steps"])
    readings = []
    while steps < limit:
        n = min(h, limit - steps)
        for _ in range(n):
            sim.runTimeStep()
        steps += n
        e, moved = kinetic_energy(sim, central)
        if moved > VERLET_SHARE * settings["verlet_distance_m"]:
            return steps, moved
        readings.append(e)
        if len(readings) >= 2 and readings[-1] < readings[-2]:
            break
        if len(readings) >= 3:
            k0, k1, k2 = readings[-3:]
            curve = k0 - 2.0 * k1 + k2
            if curve < 0.0:
                # Vertex of the parabola through (-h, k0), (0, k1), (h, k2), from the last one.
                ahead = h * (k0 - k2) / (2.0 * curve) - h
                if 0.0 <= ahead <= h:
                    for _ in range(int(round(ahead))):
                        sim.runTimeStep()
                    steps += int(round(ahead))
                    break
    zero = Vec3(0.0, 0.0, 0.0)
    for k in range(len(balls)):
        sim.setParticleVelocity(k, zero)
        if not central:
            sim.setParticleAngularVelocity(k, zero)
    return steps, None


HELD_BITS = ((1, 2), (2, 0), (4, 1))  # (tag bit, component): z-support, x-pin, y-pin


def read_start(run_dir, n):
    """start.csv's displacement per ball (m), in id order."""
    _, rows = read_csv(os.path.join(run_dir, "start.csv"))
    if len(rows) != n:
        raise ValueError("start.csv has %d rows, balls.csv %d" % (len(rows), n))
    out = []
    for k, row in enumerate(rows):
        if int(row[0]) != k:
            raise ValueError("start.csv row %d has id %s" % (k + 1, row[0]))
        u = tuple(float(v) for v in row[1:4])
        if not all(math.isfinite(c) for c in u):
            raise ValueError("start.csv row %d is not finite: %s" % (k + 1, row[1:4]))
        out.append(u)
    return out


def start_residual(sim, balls, dt, visc, load_norm):
    """|unbalanced force on the free components| / |load| of the step just run from rest: the
    force of each component from the velocity it left, m v (1 + c dt) / dt; the components a
    wall holds (tags of balls.csv) are left out, as bbr-dem's residual leaves out held DOFs."""
    tags = [int(row[6]) for row in balls]
    s = 0.0
    for p in sim.getParticleList():
        k = p.getId()
        v = p.getLinearVelocity()
        f = [p.getMass() * v[c] * (1.0 + visc * dt) / dt for c in range(3)]
        held = [c for bit, c in HELD_BITS if tags[k] & bit]
        s += sum(f[c] * f[c] for c in range(3) if c not in held)
    return math.sqrt(s) / load_norm


if __name__ == "__main__":
    try:
        main(os.getcwd())
    except BaseException:
        # An exception left uncaught would leave the workers waiting and mpirun hanging
        # (measured): print it and end the whole job now.
        traceback.print_exc()
        sys.stderr.flush()
        sys.stdout.flush()
        os._exit(EXIT_EXCEPTION)
