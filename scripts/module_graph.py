#!/usr/bin/env python3
"""Prints the dependencies between shoal's modules and fails if they form a cycle: the layout is
only an architecture if every dependency points one way. Checked at two depths: the top-level
modules (folders and files of src/), and every module file (`learn::td3::cpu` and the like).
    python3 scripts/module_graph.py [--files]
"""
import os, re, sys
from collections import defaultdict

src = os.path.join(os.path.dirname(__file__), '..', 'src')
files_level = '--files' in sys.argv
edges = defaultdict(set)
for root, _, files in os.walk(src):
    for f in files:
        if not f.endswith('.rs'):
            continue
        rel = os.path.relpath(os.path.join(root, f), src)
        if rel.startswith('bin' + os.sep) or rel == 'lib.rs':
            continue
        parts = rel.removesuffix('.rs').split(os.sep)
        if parts[-1] == 'mod':
            parts = parts[:-1]
        top = '::'.join(parts) if files_level else parts[0]
        text = open(os.path.join(root, f)).read()
        # Strip comments (doc links name modules without depending on them) and the tests.
        text = re.sub(r'//[^\n]*', '', text)
        text = text.split('#[cfg(test)]')[0]
        for m in re.finditer(r'\bcrate::((?:[a-z_0-9]+::)*[a-z_0-9]+)', text):
            path = m.group(1).split('::')
            if files_level:
                # The longest prefix that is a module file.
                target = None
                for k in range(len(path), 0, -1):
                    cand = os.path.join(src, *path[:k])
                    if os.path.exists(cand + '.rs') or os.path.exists(os.path.join(cand, 'mod.rs')):
                        target = '::'.join(path[:k])
                        break
                if target is None:
                    continue
            else:
                target = path[0]
            if target != top and not top.startswith(target + '::') and not target.startswith(top + '::'):
                edges[top].add(target)
for k in sorted(edges):
    print(f"{k:10} -> {', '.join(sorted(edges[k]))}")
# Cycle check (depth-first search).
state = {}
def visit(n, path):
    state[n] = 1
    for m in edges.get(n, ()):
        if state.get(m) == 1:
            print('cycle:', ' -> '.join(path + [n, m]))
            sys.exit(1)
        if m not in state:
            visit(m, path + [n])
    state[n] = 2
for n in list(edges):
    if n not in state:
        visit(n, [])
print('no cycles')
