"""Independent groups of a snippet's instances, and the part of a compiled snippet that one group is.

Two instances are in one group when something ties them in some keyframe: a constraint between them, an
attachment (a sitter and its chair, a plate and the table it lies on), or a top an item nobody holds may rest on
(a loose item and every instance it may lie on). An instance's keyframes are one group's too: its variables over
the snippet are found together. Instances of different groups share no constraint; they only have to keep out of
each other's way (colliders, passages), and that is what :func:`solver.pipeline.instantiate` keeps by solving
the groups one after the other, each with the groups before it pinned where they were put
(:meth:`constraints.compiler.CompiledConstraints.subset`).
"""

from __future__ import annotations

from constraints.compiler import CompiledConstraints


def independent_groups(compiled: CompiledConstraints) -> list[list[int]]:
    """The instances (indices into ``compiled.instances``, ascending) of each independent group, the groups in
    the order of their first instance."""
    n = len(compiled.instances)
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def join(i: int, j: int) -> None:
        a, b = find(i), find(j)
        if a != b:
            parent[max(a, b)] = min(a, b)

    index = {node_id: i for i, node_id in enumerate(compiled.instances)}
    for group in compiled.groups:
        for u, v in zip(group.u_index.tolist(), group.v_index.tolist(), strict=True):
            join(u, v)
    attached = set()
    for a in compiled.attachments:
        join(index[a.child], index[a.parent])
        attached.add((a.frame, a.child))
    spec, cats = compiled.spec, compiled.categories
    holders: dict[str, set[str]] = {}
    for k, frame in enumerate(compiled.keyframes):  # a loose item, and every top it may rest on in the keyframe
        here = [index[node.id] for node in frame.nodes]
        for i in here:
            if cats[i].kind != "item" or (k, compiled.instances[i]) in attached:
                continue
            if cats[i].name not in holders:
                holders[cats[i].name] = set(spec.surfaces_for(cats[i]))
            for j in here:
                if j != i and cats[j].name in holders[cats[i].name]:
                    join(i, j)
    out: dict[int, list[int]] = {}
    for i in range(n):
        out.setdefault(find(i), []).append(i)
    return sorted(out.values(), key=lambda members: members[0])
