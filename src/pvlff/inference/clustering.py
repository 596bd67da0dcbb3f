"""Instances from rendered or queried instance features: HDBSCAN on a subsample, the cluster
hierarchy it builds, and assignment of every pixel or point to a cluster centre.

The finest instances are the clusters HDBSCAN selects from its condensed cluster tree (its
leaves with `selection: leaf`, or by excess of mass as published with `eom`), called leaves
here; a cluster's centre is the normalised mean of its exemplars (as published). A pixel goes to
the leaf centre of highest cosine similarity (noise is never kept). Coarser levels replace every leaf by its ancestor
`level` steps up the tree (never the root, which is everything), so that each coarse segment is
exactly a union of finer ones. Clusters are saved next to the checkpoint, so later views and
points of the same field get the same ids.
"""

from __future__ import annotations

import logging
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import hdbscan
import numpy as np
from joblib import Memory

from data_modules.atomic import atomic_file

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class InstanceClusters:
    centres: np.ndarray  # [K, D] unit centres of the leaves (the finest instances)
    leaf_node: np.ndarray  # [K] tree node of each leaf
    parent: np.ndarray  # [T] parent node of each tree node, -1 for the root (node 0)
    birth: np.ndarray  # [T] HDBSCAN lambda at which each node appears (0 for the root)
    size: np.ndarray  # [T] points of the clustered sample in each node
    epsilon: float  # the selection epsilon used (instances.epsilon, or the one the tree showed)
    settings: dict  # what produced them (compared before reuse)

    @property
    def depth(self) -> np.ndarray:
        """[T] steps from each node to the root."""
        depth = np.zeros(len(self.parent), np.int64)
        for node in range(1, len(self.parent)):  # parents are numbered before their children
            depth[node] = depth[self.parent[node]] + 1
        return depth

    @property
    def levels(self) -> int:
        """Number of distinct levels: 0 (the leaves) to levels - 1 (the root's children)."""
        return max(int(self.depth[self.leaf_node].max()), 1)

    def assign(self, features: np.ndarray, chunk: int = 65536) -> np.ndarray:
        """Leaf index [...] of highest cosine similarity for features [..., D]."""
        flat = features.reshape(-1, features.shape[-1])
        flat = flat / np.maximum(np.linalg.norm(flat, axis=-1, keepdims=True), 1e-12)
        ids = np.concatenate(
            [(part @ self.centres.T).argmax(1) for part in np.split(flat, range(chunk, len(flat), chunk))]
        )
        return ids.reshape(features.shape[:-1])

    def node_at_level(self, level: int) -> np.ndarray:
        """[K] tree node standing for each leaf at `level` (0 = the leaf itself)."""
        if level < 0:
            raise ValueError(f"instance level must be >= 0, got {level}")
        depth = self.depth
        nodes = self.leaf_node.copy()
        for _ in range(level):
            up = depth[nodes] > 1  # stop below the root
            nodes[up] = self.parent[nodes[up]]
        return nodes

    def segments(self, leaf_ids: np.ndarray, level: int) -> np.ndarray:
        """Instance ids [...] (tree node number + 1, so 0 stays "none") of leaf ids [...] at `level`."""
        return self.node_at_level(level)[leaf_ids] + 1

    def save(self, path: Path) -> None:
        with atomic_file(path) as tmp, open(tmp, "wb") as f:
            np.savez(
                f,
                centres=self.centres,
                leaf_node=self.leaf_node,
                parent=self.parent,
                birth=self.birth,
                size=self.size,
                epsilon=self.epsilon,
                settings=np.array(repr(sorted(self.settings.items()))),
            )

    @classmethod
    def load(cls, path: Path, settings: dict) -> InstanceClusters | None:
        """The clusters saved at `path` if they were made with `settings`, else None."""
        if not path.is_file():
            return None
        with np.load(path) as data:
            if str(data["settings"]) != repr(sorted(settings.items())):
                return None
            arrays = {k: data[k] for k in ("centres", "leaf_node", "parent", "birth", "size")}
            # files of older versions hold no epsilon: theirs was the configured one
            epsilon = float(data["epsilon"]) if "epsilon" in data else float(settings["epsilon"])
            return cls(**arrays, epsilon=epsilon, settings=settings)


def common_ancestor(nodes: np.ndarray, parent: np.ndarray) -> int:
    """The deepest tree node that is an ancestor of (or is) every node of `nodes`."""
    path = [int(nodes[0])]
    while parent[path[-1]] >= 0:
        path.append(int(parent[path[-1]]))
    for node in nodes[1:]:
        up = {int(node)}
        while parent[node] >= 0:
            node = parent[node]
            up.add(int(node))
        path = path[next(i for i, p in enumerate(path) if p in up) :]
    return path[0]


def split_distances(condensed: np.ndarray) -> np.ndarray:
    """The (mutual reachability) distance at which each cluster of a condensed tree (HDBSCAN's
    rows parent, child, lambda_val, child_size) splits into its children, one per split, sorted."""
    clusters = condensed[condensed["child_size"] > 1]
    parents, first = np.unique(clusters["parent"], return_index=True)
    return np.sort(1.0 / clusters["lambda_val"][first])


def tree_epsilon(distances: np.ndarray, quantile: float) -> float:
    """A selection epsilon read from the tree's own split distances [S] (no labels, no feature
    scale): their `quantile`, so the closest share of the splits (an object's pieces part far
    closer than objects do) is undone; 0 (every split kept) for a tree without splits. (The
    widest gap between split distances does not part pieces from objects: with a realistic
    teacher the split distances run on without one, benchmarks/RESULTS.md.)"""
    return float(np.quantile(distances, quantile)) if len(distances) else 0.0


@dataclass(frozen=True)
class TreeEpsilon:
    """`instances.epsilon: tree`: the selection epsilon read from the cluster tree itself."""

    quantile: float  # of the split distances: the closest share of the splits is undone


def fit_clusters(
    features: np.ndarray,
    min_cluster_size: int,
    min_samples: int,
    selection: str,
    epsilon: float | TreeEpsilon,
    settings: dict,
) -> InstanceClusters:
    """Cluster unit features [P, D] with HDBSCAN and keep its tree of clusters; `selection` is
    HDBSCAN's cluster selection: leaf (the finest clusters) or eom (excess of mass, the library's
    default and the published code's); `epsilon` is its cluster_selection_epsilon: a selected
    cluster that split from its sibling at a (mutual reachability) distance below it is replaced
    by the ancestor that split at epsilon or more (0: none replaced); a `TreeEpsilon` reads it
    from the tree's own split distances (`tree_epsilon`). The result's `epsilon` is the one used."""
    if len(features) < 2 * min_cluster_size:
        raise ValueError(f"{len(features)} features cannot form clusters of at least {min_cluster_size}")
    if selection not in ("leaf", "eom"):
        raise ValueError(f"instances.selection must be leaf or eom, got {selection!r}")
    if not isinstance(epsilon, TreeEpsilon) and epsilon < 0:
        raise ValueError(f"instances.epsilon must be >= 0 or tree, got {epsilon}")

    def fit(eps: float, memory: Memory) -> hdbscan.HDBSCAN:
        return hdbscan.HDBSCAN(
            min_cluster_size=min_cluster_size,
            min_samples=min_samples,
            cluster_selection_method=selection,
            cluster_selection_epsilon=eps,
            prediction_data=True,  # for the exemplars
            allow_single_cluster=True,
            memory=memory,
        ).fit(features.astype(np.float64))

    if isinstance(epsilon, TreeEpsilon):  # the tree of every split, then selected with the epsilon it shows
        with tempfile.TemporaryDirectory() as cache:
            memory = Memory(cache, verbose=0)  # the second fit reuses the first's spanning tree
            clusterer = fit(0.0, memory)
            epsilon = tree_epsilon(split_distances(clusterer.condensed_tree_.to_numpy()), epsilon.quantile)
            clusterer = fit(epsilon, memory) if epsilon > 0 else clusterer
    else:
        clusterer = fit(float(epsilon), Memory(None))
    raw = clusterer.condensed_tree_.to_numpy()  # rows (parent, child, lambda_val, child_size)
    n = len(features)
    clusters = raw[raw["child_size"] > 1]
    old_ids = np.concatenate([[n], clusters["child"]])  # the root is node n in HDBSCAN's numbering
    order = np.argsort(old_ids)  # HDBSCAN numbers parents before children
    old_ids = old_ids[order]
    new_of = {int(old): new for new, old in enumerate(old_ids)}
    parent = np.full(len(old_ids), -1, np.int64)
    birth = np.zeros(len(old_ids))
    size = np.full(len(old_ids), n, np.int64)
    for row in clusters:
        node = new_of[int(row["child"])]
        parent[node], birth[node], size[node] = new_of[int(row["parent"])], row["lambda_val"], row["child_size"]
    labels = clusterer.labels_
    points = raw[raw["child_size"] == 1]
    point_parent = np.empty(n, np.int64)
    point_parent[points["child"]] = points["parent"]
    leaves = sorted(set(labels[labels >= 0].tolist()))
    if not leaves:  # nothing stands out: one instance of everything
        centre = features.mean(0, keepdims=True)
        return InstanceClusters(
            centre / np.linalg.norm(centre), np.array([0]), parent[:1], birth[:1], size[:1], epsilon, settings
        )
    # a selected cluster's points fall out of it or of the clusters below it (none below a leaf):
    # the cluster is their parents' common ancestor
    new_id = np.vectorize(new_of.__getitem__)
    leaf_node = np.array([common_ancestor(new_id(np.unique(point_parent[labels == k])), parent) for k in leaves])
    centres = np.stack([clusterer.exemplars_[k].mean(0) for k in leaves])
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    return InstanceClusters(centres.astype(np.float32), leaf_node, parent, birth, size, float(epsilon), settings)


def clusters_file(checkpoint: Path) -> Path:
    """Where the instance clusters of a checkpoint are saved: beside it."""
    return Path(checkpoint).with_suffix(".clusters.npz")


@dataclass(frozen=True)
class ClusterSettings:
    """The `instances` group (conf/instances/hdbscan.yaml, where the defaults and their reasons live)."""

    sample: int  # features clustered, drawn at random
    min_cluster_size: int
    min_samples: int
    selection: str  # leaf or eom
    epsilon: float | str  # HDBSCAN's cluster_selection_epsilon, or tree: read from the cluster tree
    epsilon_quantile: float  # epsilon=tree: the quantile of the tree's split distances
    refit: bool  # cluster again even where clusters of these settings are saved

    def identity(self, step: int, views: str, seed: int) -> dict:
        """What saved clusters must have been fitted with to be reused (these settings but refit,
        the views, the checkpoint step and the seed)."""
        return {
            "step": step,
            "views": views,
            "sample": int(self.sample),
            "min_cluster_size": int(self.min_cluster_size),
            "min_samples": int(self.min_samples),
            "selection": str(self.selection),
            "epsilon": self.epsilon if self.epsilon == "tree" else float(self.epsilon),
            "epsilon_quantile": float(self.epsilon_quantile),
            "seed": int(seed),
        }


def run_clusters(
    c: ClusterSettings, path: Path, identity: dict, seed: int, features: Callable[[], np.ndarray]
) -> InstanceClusters:
    """A trained run's instance clusters: those saved at `path` with `identity` (unless
    c.refit), else HDBSCAN on a random subsample of features() (unit features [N, D], computed
    only then), saved at `path` for the next evaluation or query."""
    saved = None if c.refit else InstanceClusters.load(path, identity)
    if saved is not None:
        log.info("instance clusters reused from %s", path)
        return saved
    feats = features()
    rng = np.random.default_rng(seed)
    sample = feats[rng.choice(len(feats), min(len(feats), c.sample), replace=False)]
    epsilon = TreeEpsilon(float(c.epsilon_quantile)) if c.epsilon == "tree" else float(c.epsilon)
    clusters = fit_clusters(sample, c.min_cluster_size, c.min_samples, c.selection, epsilon, identity)
    clusters.save(path)
    log.info(
        "%d instance clusters (%d levels, selection epsilon %.4f) from %d features -> %s",
        len(clusters.centres),
        clusters.levels,
        clusters.epsilon,
        len(sample),
        path,
    )
    return clusters
