"""bbr-dem's YADE driver: runs the exact bonded beam bbr-dem exported into a run directory.

Usage: python3 bbr_yade_driver.py RUN_DIR   (YADE's library on sys.path, see BBR_YADE_LIB below)

Reads (written by src/engine/yade.rs, numbers as shortest round-trip decimals):
  settings.json  model, counts, time step, damping, tolerance, max_steps, check_interval, groups
  balls.csv      id,x_m,y_m,z_m,radius_m,mass_kg,inertia_kg_m2,blocked   (blocked: YADE blockedDOFs)
  bonds.csv      bond,i,j,kn_n_per_m,ks_n_per_m,kr_nm_per_rad,ktw_nm_per_rad
  loads.csv      id,fx_n,fy_n,fz_n
  start.csv      id,ux_m,uy_m,uz_m   (only for a warm start: settings.json's warm_start)
Writes (repr floats, full precision), then status.json last:
  displacements.csv  id,ux_m,uy_m,uz_m,rx_rad,ry_rad,rz_rad     (state.displ(), state.rot())
  bond_forces.csv    bond,id1,id2, normalForce, shearForce, moment_bending, moment_twist (x,y,z each)
                     exactly as YADE holds them (interaction id1 -> id2; the Rust side converts)
  status.json        outcome, converged, steps, residual, wall times, history, interaction counts,
                     and for a warm start start_residual (the residual at the start, before any
                     motion)
Prints progress lines "bbr-yade progress step=... residual=... deflection_m=... elapsed_s=..." on
stdout for the Rust side.

Why it is built this way (facts measured on YADE 2023.02a, see docs/ENGINES.md):
- no collider: the bonds are exactly the exported pairs, made with utils.createInteraction, which
  also joins the non-touching face-diagonal pairs of the central lattice;
- the stiffness of every interaction is set directly on its CohFrictPhys (YADE's own conversion
  from a Young's modulus is not the paper's), unp = the initial penetrationDepth so that distant
  pairs start at zero force, adhesion huge and fragile off so that no bond breaks or slides;
- YADE's own criteria do not fit (unbalancedForce keeps the support reactions): convergence is
  |unbalanced force on the free DOFs| / |load| (moments over R) <= tolerance, decided here;
- a NaN blow-up does not raise in YADE: the residual and every written value are checked here.
- a warm start makes the interactions on the undeformed geometry (unp as above), then moves each
  body to refPos + u: the rest state stays the lattice's and displ() stays relative to it.
"""

import json
import math
import os
import sys
import time

from bbr_yade_common import add_balls, bonded_loop, import_yade, read_csv

OUTCOME_CONVERGED = "converged"
OUTCOME_NOT_CONVERGED = "not-converged"
OUTCOME_NON_FINITE = "non-finite"
OUTCOME_INTERACTIONS = "interaction-count"
OUTCOME_STALLED = "stalled"

# Stall test: the run stops when the last window of steps did not at least halve the best residual
# (STALL_GAIN). The window is a quarter of the steps so far (at least STALL_MIN_CHECKS checks), so
# only a decay slower than a factor 2 per third of the run could be cut; what stops is a residual
# sitting at its round-off floor (each bond force carries ~kn * eps * |position| of noise, which a
# tolerance set too low for a small load can never get under). The floor is noisy: a gain close
# to 1 keeps finding new records in the noise and never stops (seen: 1.6e6 steps at a 2.3e-7
# floor with a 2e-7 tolerance).
# A slender beam under local damping can also decay slower than that while it is still far from
# equilibrium (the paper beam's row: residual 5e-2 at 20,000 steps, deflection still rising 1 % per
# quarter-run), so a stall also needs the midspan deflection to have stopped moving: less than
# STALL_DEFLECTION_CHANGE (relative) over the window.
STALL_GAIN = 0.5
STALL_MIN_CHECKS = 50
STALL_WINDOW_FRACTION = 0.25
STALL_DEFLECTION_CHANGE = 1e-6
# How often a run whose check met the tolerance but whose consistent final state did not goes on.
FINAL_PASS_RESUMES = 10

# Large enough never to be reached, small enough that YADE may square it without overflow.
HUGE_ADHESION = 1e100

START = time.time()


def say(kind, **fields):
    """One machine-readable line on stdout: 'bbr-yade KIND key=value ...'."""
    parts = " ".join("%s=%s" % (k, v) for k, v in fields.items())
    print("bbr-yade %s %s" % (kind, parts), flush=True)


def fmt(x):
    return repr(float(x))


def finite_or_none(x):
    return float(x) if math.isfinite(x) else None


def main(run_dir):
    settings = json.load(open(os.path.join(run_dir, "settings.json")))
    yade, utils, Vector3 = import_yade()
    O = yade.Omega()
    W = yade.wrapper

    central = settings["model"] == "central"
    n_balls = settings["particles"]
    n_bonds = settings["bonds"]

    # ---- balls ----------------------------------------------------------------------------
    _, balls = read_csv(os.path.join(run_dir, "balls.csv"))
    if len(balls) != n_balls:
        raise ValueError("balls.csv has %d rows, settings.json says %d" % (len(balls), n_balls))
    radius, blocked = add_balls(O, W, utils, Vector3, balls, central, fragile=False)

    # ---- engines (the InteractionLoop's functors also serve createInteraction) -------------
    law, loop = bonded_loop(W)
    # Placed between the force pass and the integrator, alive only for the final evaluation pass:
    # forces are then computed at the final positions and nothing moves afterwards.
    freezer = W.PyRunner(command="freeze_all()", iterPeriod=1, dead=True)
    scheme = settings["scheme"]
    if scheme not in SCHEMES:
        raise ValueError("settings.json: scheme %r is not one of %s" % (scheme, SCHEMES))
    kinetic = scheme == SCHEME_KINETIC
    # Kinetic damping runs the undamped leapfrog; its restart test (kinetic_peak below) sits
    # between the force pass and the integrator, where native-explicit makes the same decision.
    restarter = W.PyRunner(command="kinetic_peak()", iterPeriod=1, dead=not kinetic)
    newton = W.NewtonIntegrator(damping=0.0 if kinetic else settings["damping"], gravity=(0, 0, 0))
    O.engines = [W.ForceResetter(), loop, restarter, freezer, newton]
    O.dt = settings["dt_s"]

    # ---- bonds -----------------------------------------------------------------------------
    _, bonds = read_csv(os.path.join(run_dir, "bonds.csv"))
    if len(bonds) != n_bonds:
        raise ValueError("bonds.csv has %d rows, settings.json says %d" % (len(bonds), n_bonds))
    interactions = []
    for k, row in enumerate(bonds):
        i, j = int(row[1]), int(row[2])
        kn, ks, kr, ktw = (float(v) for v in row[3:7])
        inter = utils.createInteraction(i, j)
        p = inter.phys
        p.kn = kn
        p.ks = ks
        p.kr = kr
        p.ktw = ktw
        p.unp = inter.geom.penetrationDepth
        p.normalAdhesion = HUGE_ADHESION
        p.shearAdhesion = HUGE_ADHESION
        p.fragile = False
        p.cohesionBroken = False
        p.tangensOfFrictionAngle = 0.0
        # Negative switches rolling/twisting plasticity off; 0 would clip the moments to
        # 0 * |normal force| = 0 (and log a warning per interaction per step).
        p.maxRollPl = -1.0
        p.maxTwistPl = -1.0
        p.momentRotationLaw = not central
        interactions.append(inter)
    created = len(O.interactions)
    say("phase", name="setup", particles=n_balls, bonds=n_bonds, interactions=created,
        elapsed_s="%.3f" % (time.time() - START))

    status = {
        "format": 1,
        "yade_version": getattr(yade.config, "version", "unknown"),
        "particles": n_balls,
        "bonds": n_bonds,
        "interactions_created": created,
        "interactions_final": None,
        "dt_s": O.dt,
        "scheme": scheme,
        "damping": settings["damping"],
        "tolerance": settings["tolerance"],
        "check_interval": settings["check_interval"],
        "max_steps": settings["max_steps"],
        "threads": int(os.environ.get("OMP_NUM_THREADS", "0") or 0),
        "steps": 0,
        "residual": None,
        "history": [],
        "residual_history": [],
    }
    setup_s = time.time() - START

    if created != n_bonds:
        finish(run_dir, status, OUTCOME_INTERACTIONS, setup_s, 0.0, O)
        return

    # ---- loads and the residual ------------------------------------------------------------
    _, loads = read_csv(os.path.join(run_dir, "loads.csv"))
    load_sq = 0.0
    load_rows = []
    for row in loads:
        f = [float(v) for v in row[1:4]]
        load_rows.append((int(row[0]), f))
        O.forces.setPermF(int(row[0]), Vector3(*f))
        load_sq += sum(c * c for c in f)
    load_norm = math.sqrt(load_sq) or 1.0  # an unloaded beam: absolute residual
    # The load's smooth ramp t/T - sin(2 pi t/T)/(2 pi) (native-explicit's), set before every
    # step's force pass until it ends; no convergence is declared before then.
    ramp_s = float(settings.get("ramp_s", 0.0))
    RAMP.update(rows=load_rows, ramp_s=ramp_s, Vector3=Vector3)
    ramper = W.PyRunner(command="ramp_load()", iterPeriod=1, dead=ramp_s <= 0.0)
    O.engines = [ramper] + O.engines
    if ramp_s > 0.0:
        ramp_load()

    # Free DOFs per ball: (id, translational axes, rotational axes, 1/R).
    free = []
    for k in range(n_balls):
        t_axes = [a for a, c in enumerate("xyz") if c not in blocked[k]]
        r_axes = [] if central else [a for a, c in enumerate("XYZ") if c not in blocked[k]]
        if t_axes or r_axes:
            free.append((k, t_axes, r_axes, 1.0 / radius[k]))

    def residual():
        s = 0.0
        for k, t_axes, r_axes, inv_r in free:
            if t_axes:
                f = O.forces.f(k)
                for a in t_axes:
                    s += f[a] * f[a]
            if r_axes:
                t = O.forces.t(k)
                for a in r_axes:
                    s += (t[a] * inv_r) ** 2
        return math.sqrt(s) / load_norm

    KINETIC.update(utils=utils, free=free, dt=O.dt, dt_max=O.dt)
    deflection_ids = settings["deflection_ids"]
    blocked_dofs = {b.id: b.state.blockedDOFs for b in O.bodies}
    if settings.get("warm_start", False):
        if ramp_s > 0.0:
            raise ValueError("settings.json: a warm start with a load ramp (ramp_s > 0)")
        status["start_residual"] = finite_or_none(
            warm_start(run_dir, O, Vector3, n_balls, residual, freezer, restarter, blocked_dofs))

    def deflection():
        return -sum(O.bodies[k].state.displ()[2] for k in deflection_ids) / len(deflection_ids)

    # ---- relax -----------------------------------------------------------------------------
    # One O.run for the whole relaxation: O.run(n, wait=True) costs tens of ms per call, so the
    # residual checks run inside the loop, in a PyRunner after the integrator, which pauses the
    # run when the residual meets the tolerance or stops being finite.
    tol = settings["tolerance"]
    max_steps = settings["max_steps"]
    run = {"outcome": OUTCOME_NOT_CONVERGED, "steps": 0, "residual": float("inf")}

    def check():
        steps = O.iter + 1  # the current step has run its integrator already
        res = residual()
        d = deflection()
        run["steps"] = steps
        run["residual"] = res
        status["history"].append([steps, finite_or_none(d)])
        status["residual_history"].append([steps, finite_or_none(res)])
        say("progress", step=steps, max_steps=max_steps, residual=fmt(res), deflection_m=fmt(d),
            restarts=KINETIC["restarts"], elapsed_s="%.3f" % (time.time() - START))
        if not (math.isfinite(res) and math.isfinite(d)):
            run["outcome"] = OUTCOME_NON_FINITE
            O.pause()
        elif O.time < ramp_s:
            pass
        elif res <= tol:
            run["outcome"] = OUTCOME_CONVERGED
            O.pause()
        elif stalled(status["residual_history"], status["history"]):
            run["outcome"] = OUTCOME_STALLED
            O.pause()

    global CHECK
    CHECK = check
    checker = W.PyRunner(command="run_check()", iterPeriod=settings["check_interval"])
    O.engines = O.engines + [checker]
    run_start = time.time()
    resumed = 0
    while True:
        O.run(max(max_steps - O.iter, 1), True)
        steps = O.iter
        checker.dead = True
        outcome = run["outcome"]
        res = run["residual"]
        if outcome == OUTCOME_NON_FINITE:
            break
        # ---- final evaluation pass: forces at the final positions, no motion ----------------
        # The checks above read forces of the step's start positions; this pass makes the
        # written positions, forces and residual one consistent state.
        restarter.dead = True
        freezer.dead = False
        O.step()
        res = residual()
        if not math.isfinite(res):
            outcome = OUTCOME_NON_FINITE
            break
        if res <= tol:
            # Converged means: the consistent final state meets the tolerance.
            outcome = OUTCOME_CONVERGED
            break
        if outcome == OUTCOME_CONVERGED and resumed < FINAL_PASS_RESUMES and O.iter < max_steps:
            # The check's state met the tolerance and the consistent one did not (kinetic
            # damping stops with the balls moving, and near the round-off floor one step of
            # motion can cross it): relax on from rest.
            resumed += 1
            freezer.dead = True
            for b in O.bodies:
                b.state.blockedDOFs = blocked_dofs[b.id]
            restarter.dead = not kinetic
            KINETIC["last"] = 0.0
            KINETIC["positive"] = 0
            checker.dead = False
            run["outcome"] = OUTCOME_NOT_CONVERGED
            continue
        if outcome != OUTCOME_STALLED:
            outcome = OUTCOME_NOT_CONVERGED
        break
    run_s = time.time() - run_start
    status["steps"] = steps
    status["kinetic_restarts"] = KINETIC["restarts"]
    status["final_pass_resumes"] = resumed
    status["residual"] = finite_or_none(res)
    status["converged"] = outcome == OUTCOME_CONVERGED

    # ---- write back ------------------------------------------------------------------------
    non_finite = write_output(run_dir, O, n_balls, interactions)
    if non_finite and outcome != OUTCOME_NON_FINITE:
        outcome = OUTCOME_NON_FINITE
        status["converged"] = False
    finish(run_dir, status, outcome, setup_s, run_s, O)


def warm_start(run_dir, O, Vector3, n_balls, residual, freezer, restarter, blocked_dofs):
    """Moves every body to refPos + start.csv's displacement (the interactions exist already, made
    on the undeformed geometry, so their rest state is the lattice's), then makes one force pass
    with every ball frozen: the residual it returns is YADE's own at the start, before any motion.
    Velocities are zero and the blocked DOFs are restored afterwards."""
    _, rows = read_csv(os.path.join(run_dir, "start.csv"))
    if len(rows) != n_balls:
        raise ValueError("start.csv has %d rows, settings.json says %d" % (len(rows), n_balls))
    for k, row in enumerate(rows):
        if int(row[0]) != k:
            raise ValueError("start.csv row %d has id %s (ids must be 0..n-1 in order)" % (k, row[0]))
        u = [float(v) for v in row[1:4]]
        if not all(math.isfinite(c) for c in u):
            raise ValueError("start.csv row %d is not finite: %s" % (k, row[1:4]))
        st = O.bodies[k].state
        st.pos = st.refPos + Vector3(*u)
    was_dead = restarter.dead
    restarter.dead = True
    freezer.dead = False
    O.step()
    res = residual()
    freezer.dead = True
    restarter.dead = was_dead
    for b in O.bodies:
        b.state.blockedDOFs = blocked_dofs[b.id]
        b.state.vel = (0, 0, 0)
        b.state.angVel = (0, 0, 0)
    say("phase", name="warm-start", start_residual=fmt(res), elapsed_s="%.3f" % (time.time() - START))
    return res


CHECK = None

RAMP = {"rows": [], "ramp_s": 0.0, "Vector3": None}


def ramp_load():
    """The load at the next step's time on the ramp; the ramp's runner stops itself at its end."""
    O = __import__("yade").Omega()
    T = RAMP["ramp_s"]
    t = O.time + O.dt
    if t >= T:
        factor = 1.0
    else:
        u = t / T
        factor = u - math.sin(2.0 * math.pi * u) / (2.0 * math.pi)
    V = RAMP["Vector3"]
    for k, f in RAMP["rows"]:
        O.forces.setPermF(k, V(factor * f[0], factor * f[1], factor * f[2]))
    if factor == 1.0:
        for e in O.engines:
            if getattr(e, "command", "") == "ramp_load()":
                e.dead = True

# Kinetic damping (M. R. Barnes, "Form finding and analysis of tension structures by dynamic
# relaxation", Int. J. Space Structures 14 (1999) 89-104): the undamped run goes on while the
# total kinetic energy rises; when it fell over the last step (a peak was passed) the run starts
# again from rest at the current positions. Checked after the force pass and before the
# integrator, on the half-step velocities the last integrator pass left. The restart sets each
# free DOF's velocity to -(dt/2) F/m, so that the integrator's v += dt F/m leaves the leapfrog's
# starting half step (dt/2) F/m (a plain zero would leave dt F/m, which gives the highest modes
# energy at every restart; native-explicit diverged that way). The same decision at the same
# point of the step as native-explicit's damping=kinetic (src/solver/explicit/kinetic.rs).
SCHEME_LOCAL = "local"
SCHEME_KINETIC = "kinetic"
SCHEMES = (SCHEME_LOCAL, SCHEME_KINETIC)
KINETIC = {"last": 0.0, "restarts": 0, "utils": None, "free": None, "dt": 0.0, "dt_max": 0.0,
           "positive": 0}
# The time step after a restart, as FIRE adapts it (Bitzek et al., Phys. Rev. Lett. 97, 170201,
# 2006: N_min = 5, f_inc = 1.1, f_dec = 0.5, dt_min here 0.02 dt_max): halved at a restart,
# grown by f_inc per step after N_MIN steps of rising energy, never above the stable step.
KINETIC_N_MIN = 5
KINETIC_F_INC = 1.1
KINETIC_F_DEC = 0.5
KINETIC_DT_MIN = 0.02


def kinetic_peak():
    """Called by the kinetic-damping PyRunner after every force pass."""
    import yade

    O = yade.Omega()
    ke = KINETIC["utils"].kineticEnergy()
    if ke >= KINETIC["last"]:
        KINETIC["last"] = ke
        KINETIC["positive"] += 1
        if KINETIC["positive"] > KINETIC_N_MIN and KINETIC["dt"] < KINETIC["dt_max"]:
            KINETIC["dt"] = min(KINETIC["dt"] * KINETIC_F_INC, KINETIC["dt_max"])
            O.dt = KINETIC["dt"]
        return
    KINETIC["restarts"] += 1
    KINETIC["last"] = 0.0
    KINETIC["positive"] = 0
    if KINETIC["dt"] * KINETIC_F_DEC >= KINETIC_DT_MIN * KINETIC["dt_max"]:
        KINETIC["dt"] *= KINETIC_F_DEC
        O.dt = KINETIC["dt"]
    half = -0.5 * KINETIC["dt"]
    for k, t_axes, r_axes, _ in KINETIC["free"]:
        st = O.bodies[k].state
        # sync: under OpenMP the force pass leaves per-thread parts until the integrator sums them.
        f = O.forces.f(k, True)
        v = [0.0, 0.0, 0.0]
        for a in t_axes:
            v[a] = half * f[a] / st.mass
        st.vel = v
        t = O.forces.t(k, True)
        w = [0.0, 0.0, 0.0]
        for a in r_axes:
            w[a] = half * t[a] / st.inertia[a]
        st.angVel = w


def stalled(history, deflections):
    """The stall test above, on [[step, residual], ...] and [[step, deflection], ...]: True when
    the residual stopped falling and the deflection stopped moving."""
    if len(history) < 2 * STALL_MIN_CHECKS:
        return False
    steps = history[-1][0]
    start = steps - max(STALL_WINDOW_FRACTION * steps, history[-1][0] - history[-STALL_MIN_CHECKS][0])
    before = [r for s, r in history if s < start and r is not None]
    recent = [r for s, r in history if s >= start and r is not None]
    if not before or not recent:
        return False
    window = [d for s, d in deflections if s >= start and d is not None]
    if not window or window[-1] == 0.0:
        return False
    moved = (max(window) - min(window)) / abs(window[-1])
    return min(recent) > STALL_GAIN * min(before) and moved < STALL_DEFLECTION_CHANGE


def run_check():
    """Called by the checking PyRunner (its command string runs in this module's namespace)."""
    CHECK()


def freeze_all():
    """Called by the PyRunner of the final pass: no velocity, nothing moves in the integrator."""
    import yade

    for b in yade.Omega().bodies:
        b.state.vel = (0, 0, 0)
        b.state.angVel = (0, 0, 0)
        b.state.blockedDOFs = "xyzXYZ"


def write_output(run_dir, O, n_balls, interactions):
    """Writes displacements.csv and bond_forces.csv; returns whether any value is non-finite."""
    bad = False
    with open(os.path.join(run_dir, "displacements.csv"), "w") as f:
        f.write("id,ux_m,uy_m,uz_m,rx_rad,ry_rad,rz_rad\n")
        for k in range(n_balls):
            s = O.bodies[k].state
            vals = list(s.displ()) + list(s.rot())
            bad = bad or not all(math.isfinite(v) for v in vals)
            f.write("%d,%s\n" % (k, ",".join(fmt(v) for v in vals)))
    with open(os.path.join(run_dir, "bond_forces.csv"), "w") as f:
        f.write(
            "bond,id1,id2,normal_force_x_n,normal_force_y_n,normal_force_z_n,"
            "shear_force_x_n,shear_force_y_n,shear_force_z_n,"
            "moment_bending_x_nm,moment_bending_y_nm,moment_bending_z_nm,"
            "moment_twist_x_nm,moment_twist_y_nm,moment_twist_z_nm\n"
        )
        for k, inter in enumerate(interactions):
            p = inter.phys
            if p is None:
                # YADE erased the interaction (its balls flew apart: a run that blew up).
                vals = [float("nan")] * 12
            else:
                vals = (list(p.normalForce) + list(p.shearForce) + list(p.moment_bending)
                        + list(p.moment_twist))
            bad = bad or not all(math.isfinite(v) for v in vals)
            f.write("%d,%d,%d,%s\n" % (k, inter.id1, inter.id2, ",".join(fmt(v) for v in vals)))
    return bad


def finish(run_dir, status, outcome, setup_s, run_s, O):
    status["outcome"] = outcome
    status.setdefault("converged", False)
    status["interactions_final"] = len(O.interactions)
    status["setup_time_s"] = setup_s
    status["relax_time_s"] = run_s
    status["wall_time_s"] = time.time() - START
    # Written last and renamed into place: a status.json that exists is complete.
    tmp = os.path.join(run_dir, "status.json.tmp")
    with open(tmp, "w") as f:
        json.dump(status, f, indent=1, allow_nan=False)
    os.replace(tmp, os.path.join(run_dir, "status.json"))
    say("done", outcome=outcome, steps=status["steps"],
        residual=fmt(status["residual"]) if status["residual"] is not None else "nan",
        elapsed_s="%.3f" % status["wall_time_s"])


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.stderr.write("usage: %s RUN_DIR\n" % sys.argv[0])
        sys.exit(2)
    main(sys.argv[1])
