"""Console scripts: each runs its stage (pvlff.stages: the Hydra entry around a library function),
imported when its command runs, so that each pulls in what it needs only."""

from __future__ import annotations


def generate() -> None:
    """pvlff-generate: render a built-in procedural scene."""
    from pvlff.stages.generate import main

    main()


def precompute() -> None:
    """pvlff-precompute: run the 2D teachers over a scene and cache their outputs."""
    from pvlff.stages.precompute import main

    main()


def train() -> None:
    """pvlff-train: fit the panoptic feature field to a scene."""
    from pvlff.stages.train import main

    main()


def evaluate() -> None:
    """pvlff-eval: segment and score a trained field against the scene's labels."""
    from pvlff.stages.evaluate import main

    main()


def query() -> None:
    """pvlff-query: where phrases apply in a trained field (pictures, points, instances)."""
    from pvlff.stages.query import main

    main()


def view() -> None:
    """pvlff-view: a web viewer of a trained field's map (localhost)."""
    from pvlff.stages.view import main

    main()


def table() -> None:
    """pvlff-table: the paper's Table III from a pvlff-train multirun."""
    from pvlff.stages.table import main

    main()
