#!/usr/bin/env python3
"""Import cycles between the modules of one Rust crate (issue 20: "no import cycle
inside any crate"). Builds the module graph of CRATE_SRC_DIR from the `crate::`,
`super::` and `self::` paths in its code (comments and doc links ignored; with
--no-tests, `#[cfg(test)] mod tests` blocks too) and prints its strongly connected
components. Limits: a parent's use of a child module by a bare name (`use child::x`)
is not seen, so parent <-> child references are not counted; a child's use of its
parent's items is an edge to the parent. Exit 1 when there is a cycle.

Usage: modcycles.py CRATE_SRC_DIR [--no-tests]
"""
import os, re, sys
root = sys.argv[1]; no_tests = '--no-tests' in sys.argv
def modpath(f):
    rel = os.path.relpath(f, root)[:-3].split(os.sep)
    if rel[-1] in ('mod', 'lib', 'main'): rel = rel[:-1]
    return tuple(rel)
mods = {}
for d, _, fs in os.walk(root):
    for f in fs:
        if f.endswith('.rs'): mods[modpath(os.path.join(d, f))] = os.path.join(d, f)
def resolve(cur, parts):
    # cur: module tuple; parts: path segments after crate/super/self
    if parts[0] == 'crate': base = (); parts = parts[1:]
    elif parts[0] in ('super', 'self'):
        base = cur
        while parts and parts[0] in ('super', 'self'):
            if parts[0] == 'super': base = base[:-1]
            parts = parts[1:]
    else: return None
    # longest prefix that is a module
    best = base
    for i in range(1, len(parts) + 1):
        if base + tuple(parts[:i]) in mods: best = base + tuple(parts[:i])
    return best
edges = {m: set() for m in mods}
pat = re.compile(r'\b((?:crate|super|self)(?:::(?:\w+|\{))+)')
for m, f in mods.items():
    src = open(f).read()
    if no_tests:
        src = re.split(r'#\[cfg\(test\)\]\s*mod\s+tests', src)[0]
    src = re.sub(r'//[^\n]*', '', src)  # comments and doc links
    # expand `use x::{a, b::c}` groups one level
    for u in re.finditer(r'use\s+((?:crate|super|self)[\w:]*)::\{([^;]*)\};', src, re.S):
        for item in re.split(r',', u.group(2)):
            item = item.strip().split('{')[0].strip(': ')
            if item:
                t = resolve(m, (u.group(1) + '::' + item).split('::'))
                if t is not None and t != m and t not in m[:len(t)] : edges[m].add(t)
    for p in pat.finditer(src):
        parts = [x for x in p.group(1).split('::') if x != '{']
        t = resolve(m, parts)
        # a module's use of its own ancestors (parent's items) counts as an edge to the parent
        if t is not None and t != m: edges[m].add(t)
# Tarjan
idx, low, st, on, out, c = {}, {}, [], set(), [], [0]
sys.setrecursionlimit(10000)
def sc(v):
    idx[v] = low[v] = c[0]; c[0] += 1; st.append(v); on.add(v)
    for w in edges[v]:
        if w not in idx: sc(w); low[v] = min(low[v], low[w])
        elif w in on: low[v] = min(low[v], idx[w])
    if low[v] == idx[v]:
        comp = []
        while True:
            w = st.pop(); on.discard(w); comp.append(w)
            if w == v: break
        out.append(comp)
for v in edges:
    if v not in idx: sc(v)
name = lambda m: '::'.join(m) or 'crate'
cyc = [sorted(map(name, cc)) for cc in out if len(cc) > 1]
print(f'{root}: {len(mods)} modules, {sum(map(len, edges.values()))} edges, {len(cyc)} cycle(s)')
for cc in cyc:
    print('  cycle:', ' <-> '.join(cc))
    for a in cc:
        ta = tuple(a.split('::')) if a != 'crate' else ()
        print('    ', a, '->', ', '.join(sorted(name(b) for b in edges[ta] if name(b) in cc)))
sys.exit(1 if cyc else 0)
