#!/usr/bin/env python3
"""Lists the `use crate::...` (and `super::...`) edges between the server's modules, and fails
when they form a cycle or point up the layers (domain -> http or app, http -> app).

    .ci/server-imports.py [server/src]

Test modules (`#[cfg(test)]` onwards) are left out; a module and its own submodules count as
one (a child naming its parent with `super::` is not an edge).
"""
import os,re,sys
root=sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), '..', 'server', 'src')
mods={}
for d,_,fs in os.walk(root):
    for f in fs:
        if not f.endswith('.rs'): continue
        p=os.path.join(d,f); rel=os.path.relpath(p,root)[:-3]
        parts=rel.split(os.sep)
        if parts[-1] in ('mod','lib','main'): parts=parts[:-1]
        name='::'.join(parts) or 'crate'
        src=open(p).read()
        # drop #[cfg(test)] modules
        i=src.find('#[cfg(test)]')
        if i>=0: src=src[:i]
        refs=set()
        for m in re.finditer(r'crate::((?:\w+::)*\w+)',src):
            segs=m.group(1).split('::')
            # longest prefix that is a module: resolved later
            refs.add(tuple(segs))
        for m in re.finditer(r'\bsuper::(\w+)',src):
            base=parts[:-1] if parts[-1:] else []
            refs.add(tuple(base+[m.group(1)]))
        mods[name]=refs
names=set(mods)
edges={}
for n,refs in mods.items():
    out=set()
    for segs in refs:
        best=None
        for k in range(len(segs),0,-1):
            cand='::'.join(segs[:k])
            if cand in names: best=cand;break
        if best and best!=n and not n.startswith(best+'::') : out.add(best)
    edges[n]=out
for n in sorted(edges): print(f"{n:28} -> {', '.join(sorted(edges[n])) or '-'}")
# cycles (Tarjan)
idx={};low={};st=[];on=set();cyc=[];c=[0]
def sc(v):
    idx[v]=low[v]=c[0];c[0]+=1;st.append(v);on.add(v)
    for w in edges[v]:
        if w not in idx: sc(w);low[v]=min(low[v],low[w])
        elif w in on: low[v]=min(low[v],idx[w])
    if low[v]==idx[v]:
        comp=[]
        while True:
            w=st.pop();on.discard(w);comp.append(w)
            if w==v:break
        if len(comp)>1: cyc.append(comp)
for v in edges:
    if v not in idx: sc(v)
print("module cycles:", cyc or "none")
top=lambda n:n.split('::')[0]
layer={}
for n,o in edges.items():
    for w in o:
        if top(w)!=top(n): layer.setdefault(top(n),set()).add(top(w))
print("layer edges:", {k:sorted(v) for k,v in sorted(layer.items())})

order = {"config": 0, "domain": 1, "http": 2, "app": 3}
upward = [(a, b) for a, bs in layer.items() for b in bs if order.get(b, -1) > order.get(a, -1)]
print("upward layer edges:", upward or "none")
sys.exit(1 if cyc or upward else 0)
