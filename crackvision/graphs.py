"""A mosaic as networkx graphs: the crack graph and the cell adjacency graph.

:func:`crack_graph` is the planar graph of the cracks (junctions and the straight edges
between them), :func:`cell_graph` the dual: one node per cell, an edge between cells
that share a crack. Both carry the quantities crackvision measures as attributes, so
any networkx analysis (degree distributions, shortest paths across the mosaic,
clustering, communities of cells) runs on them directly.

Examples
--------
The coordination of a honeycomb's interior cells and the junction types of its cracks:

>>> import networkx as nx
>>> from collections import Counter
>>> from crackvision.synth import hexagon_lattice
>>> m = hexagon_lattice(6, 6)
>>> cells = cell_graph(m)
>>> sorted(Counter(d for c, d in cells.degree() if cells.nodes[c]["interior"]).items())
[(6, 16)]
>>> cracks = crack_graph(m)
>>> {j for i, j in cracks.nodes(data="junction") if cracks.nodes[i]["interior"]}
{'Y'}
>>> u, v = m.edges[0]   # a straight edge is the shortest way between its two junctions
>>> bool(abs(nx.shortest_path_length(cracks, int(u), int(v), weight="length") - m.edge_lengths[0]) < 1e-9)
True
"""

from __future__ import annotations

import numpy as np

from .errors import ParameterError
from .mosaic import Mosaic

__all__ = ["crack_graph", "cell_graph"]


def _check(mosaic, name):
    if not isinstance(mosaic, Mosaic):
        raise ParameterError(f"{name} needs a Mosaic, got {type(mosaic).__name__}")


def crack_graph(mosaic, *, tau: float = 10.0):
    """The crack network as an undirected ``networkx.Graph``.

    Parameters
    ----------
    mosaic : Mosaic
    tau : float
        Corner tolerance, degrees, for the junction types (docs/metrics.md).

    Returns
    -------
    networkx.Graph
        Node ``i`` is the mosaic's node ``i``, with attributes ``pos`` (x, y in mosaic
        units), ``junction`` (``"T"``, ``"Y"``, ``"X"``, or ``""`` where fewer than three
        cells meet), ``corner_degree`` (n_k), ``interior`` (an interior node: every
        incident cell interior) and ``on_boundary`` (on the domain's boundary). Each
        edge has ``length`` (mosaic units) and ``cells`` (the two cell indices, -1
        outside the mosaic). The graph's ``units`` attribute is the mosaic's.

    Examples
    --------
    >>> from crackvision.synth import square_lattice
    >>> g = crack_graph(square_lattice(3, 3))
    >>> g.number_of_nodes(), g.number_of_edges(), g.nodes[5]["junction"]
    (16, 24, 'X')
    """
    import networkx as nx

    from .metrics import junction_types, node_corner_degree

    _check(mosaic, "crack_graph")
    g = nx.Graph(units=mosaic.units)
    kinds = junction_types(mosaic, tau=tau)
    nk = node_corner_degree(mosaic, tau=tau)
    inner = np.zeros(mosaic.n_nodes, bool)
    inner[mosaic.interior_nodes] = True
    on_b = mosaic.node_on_boundary
    P = mosaic.nodes
    g.add_nodes_from((i, {"pos": (float(P[i, 0]), float(P[i, 1])), "junction": str(kinds[i]),
                          "corner_degree": int(nk[i]), "interior": bool(inner[i]),
                          "on_boundary": bool(on_b[i])}) for i in range(mosaic.n_nodes))
    E, L, C = mosaic.edges, mosaic.edge_lengths, mosaic.edge_cells
    g.add_edges_from((int(E[k, 0]), int(E[k, 1]), {"length": float(L[k]), "cells": (int(C[k, 0]), int(C[k, 1]))})
                     for k in range(len(E)))
    return g


def cell_graph(mosaic):
    """The cell adjacency graph (the mosaic's dual) as an undirected ``networkx.Graph``.

    Parameters
    ----------
    mosaic : Mosaic

    Returns
    -------
    networkx.Graph
        Node ``f`` is cell ``f``, with attributes ``area``, ``perimeter``, ``centroid``
        (x, y), ``sides`` (number of nodes of its ring) and ``interior``. Two cells are
        joined when they share at least one edge; ``length`` is the total length they
        share.

    Examples
    --------
    >>> from crackvision.synth import brick_wall
    >>> g = cell_graph(brick_wall(4, 4))   # a brick touches two bricks on each side, one at each end
    >>> {d for f, d in g.degree() if g.nodes[f]["interior"]}
    {6}
    """
    import networkx as nx

    _check(mosaic, "cell_graph")
    g = nx.Graph(units=mosaic.units)
    A, Pm, Cxy = mosaic.cell_areas, mosaic.cell_perimeters, mosaic.cell_centroids
    sides, inner = mosaic.cell_sizes, mosaic.interior
    g.add_nodes_from((f, {"area": float(A[f]), "perimeter": float(Pm[f]),
                          "centroid": (float(Cxy[f, 0]), float(Cxy[f, 1])), "sides": int(sides[f]),
                          "interior": bool(inner[f])}) for f in range(mosaic.n_cells))
    C, L = mosaic.edge_cells, mosaic.edge_lengths
    both = (C >= 0).all(axis=1) & (C[:, 0] != C[:, 1])
    a, b = np.minimum(C[both, 0], C[both, 1]), np.maximum(C[both, 0], C[both, 1])
    key = a * mosaic.n_cells + b
    uniq, inv = np.unique(key, return_inverse=True)
    shared = np.bincount(inv, weights=L[both])
    g.add_edges_from((int(k // mosaic.n_cells), int(k % mosaic.n_cells), {"length": float(s)})
                     for k, s in zip(uniq.tolist(), shared.tolist()))
    return g
