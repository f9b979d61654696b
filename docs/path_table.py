#!/usr/bin/env python3
"""The table of docs/SOLVERS.md, "Keeping the incremental law's path", from a report.json of
compare/beams.toml: each stepping engine against its own law's reference, as a share of the
beam's path-dependent part (native-newton against native-incremental) and of its tolerance."""
import json, sys
r = json.load(open(sys.argv[1]))
ms = ['deflection', 'sigma11_bottom', 'sigma11_top']
print("| beam | path part | native-explicit vs native-incremental (share) | its rel/tol | YADE vs native-incremental (share) | its rel/tol | ESyS vs native-esys-law | its rel/tol |")
print("|---|---|---|---|---|---|---|---|")
for c in r['cases']:
    rows = c['rows']
    def get(a, b, m):
        for row in rows:
            if row['a'] == a and row['b'] == b and row['measure'] == m:
                return row
    def gap(m):
        x = get('native-newton', 'native-incremental', m) or get('native-incremental', 'native-newton', m)
        return abs(x['relative_difference'])
    part = max(gap(m) for m in ms)
    out = [c['case']['id'], '%.1e' % part]
    for e, ref in [('native-explicit', 'native-incremental'), ('yade', 'native-incremental'), ('esys', 'native-esys-law')]:
        d = [get(e, ref, m)['relative_difference'] for m in ms]
        t = max(abs(get(e, ref, m)['relative_difference']) / get(e, ref, m)['tolerance'] for m in ms)
        sh = max(abs(x) for x in d) / part
        out.append(' / '.join('%+.1e' % x for x in d) + ('' if e == 'esys' else ' (%.3f)' % sh))
        out.append('%.2f' % t)
    print('| ' + ' | '.join(out) + ' |')
