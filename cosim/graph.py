"""Graph helpers of the plan: strongly connected components (Tarjan) and loop summaries."""

from __future__ import annotations

import re

#: a vector element's name, ``base[i]`` or ``base[i,j]``
ELEMENT = re.compile(r"^(.*)\[([\d,]+)\]$")


def loop_summary(loop: list[str]) -> str:
    """``a.y, a.u[1], a.u[2], b.y`` -> ``a.{u,y} <-> b.{y}``: a loop, by component."""
    groups: dict[str, dict[str, None]] = {}
    for item in loop:
        comp, _, var = item.partition(".")
        m = ELEMENT.match(var)
        groups.setdefault(comp, {})[m.group(1) if m else var] = None
    return " <-> ".join(f"{c}.{{{','.join(v)}}}" for c, v in groups.items())


def strongly_connected(edges: dict[str, list[str]]) -> list[list[str]]:
    """The strongly connected components of a directed graph (Tarjan's algorithm, iterative
    so that long chains do not hit the recursion limit)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    nodes = list(dict.fromkeys([*edges, *(d for ds in edges.values() for d in ds)]))
    for root in nodes:
        if root in index:
            continue
        work = [(root, iter(edges.get(root, ())))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    group = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        group.append(w)
                        if w == node:
                            break
                    out.append(group)
            elif child not in index:
                index[child] = low[child] = len(index)
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(edges.get(child, ()))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return out
