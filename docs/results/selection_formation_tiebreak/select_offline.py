"""Offline replay of checkpoint selection on validation.csv files (a run directory, its parent,
or a docs/results seed folder). Rule: checkpoints with formation distance RMS <= 6 m qualify; of
those within `tol` of the best validation success, the lowest `score` wins. `cur` is the
trainer's rule (highest success, the earliest of equals); `*-comb` scores dist/2 m + angle/8 deg.
Usage: python3 select_offline.py DIR..."""
import csv,sys,glob,os
def rows(run):
    f=(glob.glob(run+'/validation.csv')+glob.glob(run+'/*/validation.csv'))[0]
    return [dict((k,float(v)) for k,v in r.items()) for r in csv.DictReader(open(f))]
def pick(rs,tol,score,maxd=6.0):
    q=[r for r in rs if r['formation_dist_rmse_m']<=maxd]
    s=max(r['success_rate'] for r in q)
    c=[r for r in q if r['success_rate']>=s-tol-1e-12]
    return min(c,key=score)
ang=lambda r:r['formation_angle_rmse_deg']
comb=lambda r:r['formation_dist_rmse_m']/2.0+r['formation_angle_rmse_deg']/8.0
cur=lambda r:r['step']
for run in sys.argv[1:]:
    rs=rows(run)
    out=[run.rstrip('/').split('/')[-1]]
    for tol,name,sc in [(0,'cur',cur),(0,'tie-comb',comb),(1/256+1e-9,'1ep-comb',comb),(0.01,'1pt-comb',comb),(0.02,'2pt-comb',comb)]:
        r=pick(rs,tol,sc)
        out.append(f"{name}:{int(r['step'])}({r['success_rate']*100:.1f},{r['formation_dist_rmse_m']:.2f},{r['formation_angle_rmse_deg']:.2f})")
    print(' '.join(out))
