"""bbr-dem's YADE failure driver: the first bond to break in a beam driven down at its load balls.

Usage: python3 bbr_yade_failure.py RUN_DIR   (YADE's library on sys.path, see BBR_YADE_LIB)

Reads (written by src/engine/yade_failure.rs; balls.csv and bonds.csv as for bbr_yade_driver.py):
  failure.json   model, dt_s, damping, max_steps, load_ids, deflection_ids, rate_m_per_s, start_s,
                 tan_friction
  adhesion.csv   bond,normal_adhesion_n,shear_adhesion_n   (forces on the whole interaction)
Writes first_break.json: the first step at which an interaction lost its cohesion, which bonds,
the load (sum of the z forces of the interactions on the load balls, upward positive) and the
midspan deflection at that step, and the wall time.

The bonds are CohFrictPhys with their stiffness set directly (as in bbr_yade_driver.py), now
fragile with finite normalAdhesion / shearAdhesion: Law2_ScGeom6D_CohFrictPhys_CohesionMoment
erases an interaction whose tension exceeds normalAdhesion and marks cohesionBroken on one whose
shear force exceeds shearAdhesion. The load balls have 'z' blocked and a velocity set before each
integration so that their displacement follows the same smooth-start drive as bbr-dem's:
u = rate t^2 / (2 start) before t = start, rate (t - start/2) after.
"""

import json
import math
import os
import sys
import time

from bbr_yade_common import add_balls, bonded_loop, import_yade, read_csv

START = time.time()


def drive(t, rate, start):
    if start > 0 and t < start:
        return 0.5 * rate * t * t / start
    return rate * (t - 0.5 * start)


def main(run_dir):
    cfg = json.load(open(os.path.join(run_dir, "failure.json")))
    yade, utils, Vector3 = import_yade()
    O = yade.Omega()
    W = yade.wrapper
    central = cfg["model"] == "central"

    _, balls = read_csv(os.path.join(run_dir, "balls.csv"))
    add_balls(O, W, utils, Vector3, balls, central, fragile=True)

    law, loop = bonded_loop(W)
    watcher = W.PyRunner(command="watch()", iterPeriod=1)
    newton = W.NewtonIntegrator(damping=cfg["damping"], gravity=(0, 0, 0))
    O.engines = [W.ForceResetter(), loop, watcher, newton]
    O.dt = cfg["dt_s"]

    _, bonds = read_csv(os.path.join(run_dir, "bonds.csv"))
    _, adhesion = read_csv(os.path.join(run_dir, "adhesion.csv"))
    pairs = []
    for row, ad in zip(bonds, adhesion):
        i, j = int(row[1]), int(row[2])
        kn, ks, kr, ktw = (float(v) for v in row[3:7])
        inter = utils.createInteraction(i, j)
        p = inter.phys
        p.kn, p.ks, p.kr, p.ktw = kn, ks, kr, ktw
        p.unp = inter.geom.penetrationDepth
        p.normalAdhesion = float(ad[1])
        p.shearAdhesion = float(ad[2])
        p.fragile = True
        p.cohesionBroken = False
        p.tangensOfFrictionAngle = cfg["tan_friction"]
        p.maxRollPl = -1.0
        p.maxTwistPl = -1.0
        p.momentRotationLaw = not central
        pairs.append((i, j))
    created = O.interactions.countReal()

    load_ids = cfg["load_ids"]
    defl_ids = cfg["deflection_ids"]
    rate, start, dt = cfg["rate_m_per_s"], cfg["start_s"], O.dt
    out = {"interactions_created": created, "first_break": None}

    def broken():
        gone = []
        for k, (i, j) in enumerate(pairs):
            inter = O.interactions[i, j] if O.interactions.has(i, j) else None
            if inter is None or not inter.isReal:
                gone.append([k, i, j, "tension"])
            elif inter.phys.cohesionBroken:
                gone.append([k, i, j, "shear"])
        return gone

    state = {"real": created, "shear_check": 0}

    def watch():
        n = O.iter
        load = sum(O.forces.f(k)[2] for k in load_ids)
        real = O.interactions.countReal()
        # Shear breaks keep the interaction: look for them every 50 steps.
        state["shear_check"] += 1
        check_shear = state["shear_check"] >= 50
        if real < state["real"] or check_shear:
            state["shear_check"] = 0
            gone = broken()
            if gone:
                d = -sum(O.bodies[k].state.displ()[2] for k in defl_ids) / len(defl_ids)
                out["first_break"] = {"step": n, "bonds": gone, "load_n": load, "deflection_m": d,
                                      "shear_checked_every": 50}
                O.pause()
                return
        v = (drive((n + 1) * dt, rate, start) - drive(n * dt, rate, start)) / dt
        for k in load_ids:
            O.bodies[k].state.vel = Vector3(0.0, 0.0, -v) + Vector3(
                O.bodies[k].state.vel[0], O.bodies[k].state.vel[1], 0.0)

    global WATCH
    WATCH = watch
    t0 = time.time()
    O.run(cfg["max_steps"], True)
    out["steps"] = O.iter
    out["run_s"] = time.time() - t0
    out["wall_s"] = time.time() - START
    tmp = os.path.join(run_dir, "first_break.json.tmp")
    with open(tmp, "w") as f:
        json.dump(out, f, indent=1)
    os.replace(tmp, os.path.join(run_dir, "first_break.json"))


WATCH = None


def watch():
    WATCH()


if __name__ == "__main__":
    main(sys.argv[1])
