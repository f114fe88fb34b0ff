"""Pairs of modules that import each other, per crate of the workspace.

    python3 tools/module_cycles.py

Reads the sources (comments stripped): `crate::a::b`, `crate::{...}`, `super::x` and the
crate root's `pub use` re-exports name a module's imports. Prints `mutual: none` for every
crate whose modules form no two-module circle; standard library only.
"""
import re,os
def modname(root,path):
    rel=os.path.relpath(path,root)[:-3]; parts=rel.split('/')
    if parts[-1] in('mod','lib','main'): parts=parts[:-1]
    return '::'.join(parts)
def strip(s):
    s=re.sub(r'//[^\n]*','',s); return s
for root in ['precompute/src','studies/src','runtime/src','src','tables/src']:
    mods={}
    for d,_,fs in os.walk(root):
        for f in fs:
            if f.endswith('.rs'):
                p=os.path.join(d,f); mods[modname(root,p)]=strip(open(p).read())
    names=set(mods)
    rootsrc=mods.get('','')
    reexp={}
    for m in re.finditer(r'pub use ([a-z_]+)::(\{[^}]*\}|[A-Za-z_0-9]+)',rootsrc):
        for it in re.findall(r'[A-Za-z_0-9]+',m.group(2)): reexp[it]=m.group(1)
    def resolve(path):
        parts=path.split('::')
        for k in range(len(parts),0,-1):
            t='::'.join(parts[:k])
            if t in names and t!='': return t
        if parts and parts[0] in reexp: return reexp[parts[0]]
        return None
    edges=set()
    for m,s in mods.items():
        if m=='': continue
        refs=[]
        for g in re.finditer(r'crate::\{([^}]*)\}',s):
            refs+= [x.strip() for x in g.group(1).split(',') if x.strip()]
        refs+=re.findall(r'crate::([A-Za-z_][A-Za-z_0-9]*(?:::[A-Za-z_][A-Za-z_0-9]*)*)',s)
        base=m.split('::')[:-1]
        sup=[]
        for g in re.finditer(r'super::\{([^}]*)\}',s): sup+=[x.strip() for x in g.group(1).split(',') if x.strip()]
        sup+=re.findall(r'super::([a-z_]+)',s)
        for r in sup: refs.append('::'.join(base+[r.split('::')[0]]))
        for r in refs:
            t=resolve(r)
            if t and t!=m and not t.startswith(m+'::') and not m.startswith(t+'::'): edges.add((m,t))
    bad=[(a,b) for a,b in edges if (b,a) in edges and a<b]
    print(root, 'mutual:', bad if bad else 'none')
