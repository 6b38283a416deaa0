import json,sys,glob,statistics as st
rows=[json.loads(l) for f in sys.argv[1:] for l in open(f)]
by={}
for r in rows: by.setdefault(r['seed'],{})[r['relaxation']]=r
keys=[('mu0_steps',None),('mu0_cpu_s',None),('mu0_first_within_1pc',None)]
print("seed variant steps cpu travel | phi zstar B G (A sample)")
for s in sorted(by):
  for v,r in sorted(by[s].items()):
    m=r['mu03_state']
    print(s,v,r['mu0_steps'],round(r['mu0_cpu_s'],1),r['mu0_first_within_1pc'],'|',round(m['phi'],5),round(m['z_star'],4),'%.4e'%m['bulk'],'%.4e'%m['shear'])
print("paired differences (approach-fire - damped):")
for q in ['phi','z_star','bulk','shear']:
  d=[by[s]['approach-fire']['mu03_state'][q]-by[s]['damped']['mu03_state'][q] for s in by if 'approach-fire' in by[s] and 'damped' in by[s]]
  base=[by[s]['damped']['mu03_state'][q] for s in by if 'damped' in by[s]]
  if len(d)>1: print(q,'n=%d mean %.3e sd %.3e  t=%.2f  rel mean %.2e  sample rms %.3e'%(len(d),st.mean(d),st.stdev(d),st.mean(d)/(st.stdev(d)/len(d)**.5) if st.stdev(d)>0 else 0, st.mean(d)/st.mean(base), st.pstdev(base)))
for q in ['mu0_steps','mu0_cpu_s']:
  a=sum(by[s]['damped'][q] for s in by if len(by[s])==2); b=sum(by[s]['approach-fire'][q] for s in by if len(by[s])==2)
  print(q,'damped/approach-fire = %.2f'%(a/b))
