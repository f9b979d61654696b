#!/usr/bin/env python3
"""Per case and engine of a crosscheck report: steps, wall time, the held rows' verdicts and the
largest difference to the reference over its tolerance (docs/LOAD_CASES.md, "In the nightly
suite").

Usage: python3 docs/nightly_table.py REPORT_DIR/report.json
"""
import json,sys
rep=json.load(open(sys.argv[1]))
print("| case | engine | steps | wall (s) | held rows | largest difference / its tolerance (measure) |")
print("|---|---|---:|---:|---:|---|")
for c in rep['cases']:
    cid=c['case']['id']
    for r in c['records']:
        if r['status']!='ran':
            continue
        rows=[x for x in c['rows'] if x['a']==r['engine'] and x.get('tolerance') is not None and x['kind']=='engine']
        if not rows:
            continue
        worst=max(rows,key=lambda x: abs(x['relative_difference'] or 0)/x['tolerance'])
        verd=set(x['verdict'] for x in rows)
        print(f"| {cid} | {r['engine']} | {r.get('steps') or 0:,} | {r['wall_time_s']:.1f} | {len(rows)} {'/'.join(sorted(verd))} | {worst['relative_difference']:+.1e} / {worst['tolerance']:.0e} ({worst['measure']}, vs {worst['b']}) |")
