"""KT coverage by hand: YADE's own run directory of an eccentric beam (`bbr-dem run
compare/scenes/cases/eccentric_parallel.toml --engine yade --keep`, the run_dir of its
result.json's `outside`) rerun with every bond's twisting stiffness (ktw_nm_per_rad in bonds.csv)
times each factor, the twist angle and deflection measured as src/measure/loadcase.rs does.

    python3 docs/kt_coverage.py RUN_DIR 1 2 1.001

Prints, per factor, the midspan twist angle (mean section rotation about x of the middle
column(s) minus that of the end columns) and the midspan deflection, and their change against
the first factor.
"""
import csv, os, shutil, subprocess, sys, tempfile


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def measure(run):
    balls = rows(os.path.join(run, "balls.csv"))
    disp = {int(r["id"]): r for r in rows(os.path.join(run, "displacements.csv"))}
    xs = sorted({float(b["x_m"]) for b in balls})
    ys = [float(b["y_m"]) for b in balls]
    zs = [float(b["z_m"]) for b in balls]
    yc, zc = (min(ys) + max(ys)) / 2, (min(zs) + max(zs)) / 2
    nx = len(xs)
    mid = [nx // 2] if nx % 2 else [nx // 2 - 1, nx // 2]

    def theta(ix):
        num = den = 0.0
        for b in balls:
            if abs(float(b["x_m"]) - xs[ix]) < 1e-12:
                u = disp[int(b["id"])]
                y, z = float(b["y_m"]) - yc, float(b["z_m"]) - zc
                num += float(u["uz_m"]) * y - float(u["uy_m"]) * z
                den += y * y + z * z
        return num / den

    twist = sum(theta(c) for c in mid) / len(mid) - (theta(0) + theta(nx - 1)) / 2
    bottom = [b for b in balls if abs(float(b["z_m"]) - min(zs)) < 1e-12
              and any(abs(float(b["x_m"]) - xs[c]) < 1e-12 for c in mid)]
    defl = -sum(float(disp[int(b["id"])]["uz_m"]) for b in bottom) / len(bottom)
    return twist, defl


def run_with(src, factor):
    d = tempfile.mkdtemp(prefix="kt_coverage-")
    for f in os.listdir(src):
        if f.endswith((".csv", ".py", ".json")):
            shutil.copy(os.path.join(src, f), d)
    bonds = rows(os.path.join(src, "bonds.csv"))
    with open(os.path.join(d, "bonds.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(bonds[0].keys()))
        w.writeheader()
        for b in bonds:
            b["ktw_nm_per_rad"] = repr(float(b["ktw_nm_per_rad"]) * factor)
            w.writerow(b)
    subprocess.run(["/usr/bin/python3", "bbr_yade_driver.py", "."], cwd=d, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return measure(d)


if __name__ == "__main__":
    src, factors = sys.argv[1], [float(f) for f in sys.argv[2:]]
    base = None
    for k in factors:
        t, w = run_with(src, k)
        base = base or (t, w)
        print(f"KT x {k:<8g} twist {t:+.9e} rad ({(t - base[0]) / base[0]:+.3e})   "
              f"deflection {w:.9e} m ({(w - base[1]) / base[1]:+.3e})")
