"""Prompt sets: phrases, synonym groups and label maps, and how they are scored."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from data_modules.classes import ClassSet
from pvlff.config import config_dir
from pvlff.inference.panoptic import Denoising, predict_labels
from pvlff.inference.prompts import PromptError, Prompts, leave_out_unscored, prompt_set

# 0 void, 1 wall, 2 floor (stuff), 3 chair, 4 sofa (things)
CLASSES = ClassSet("toy", ("void", "wall", "floor", "chair", "sofa"), (False, False, False, True, True), 0)
MAPS = config_dir() / "classes" / "maps"
PROMPTS = config_dir() / "prompts"


def write(path: Path, text: str) -> str:
    path.write_text(text)
    return str(path)


def test_a_group_makes_several_phrases_one_class_and_a_lone_phrase_stands_for_its_name_or_none(tmp_path):
    file = write(tmp_path / "p.txt", "# rooms\nsofa: couch, settee, sofa\n\nwall\nthe rug\n")
    found = prompt_set("file", CLASSES, file, [], None, 16)
    assert found.words == ["couch", "settee", "sofa", "wall", "the rug"]
    assert found.class_ids.tolist() == [4, 4, 4, 1, -1]
    assert found.evaluated is None  # every class is scored
    listed = prompt_set("list", CLASSES, None, ["sofa: couch, settee", "floor"], None, 16)
    assert listed.words == ["couch", "settee", "floor"] and listed.class_ids.tolist() == [4, 4, 2]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("sofa: couch\nbeds: bed\n", r"p\.txt:2: 'beds' is not a class of the scene's set 'toy' \(wall, floor"),
        ("void: nothing\n", "'void' is not a class"),
        ("sofa: couch, , settee\n", r"p\.txt:1: an empty phrase in the group of 'sofa'"),
        ("sofa: couch\nchair: couch\n", r"duplicate prompts .*\['couch'\]"),
        ("# only comments\n\n", "no prompts"),
        ("a\nb\nc\nd\n", "more than prompts.max=3"),
    ],
)
def test_bad_phrase_files_are_refused_naming_the_line(tmp_path, text, match):
    with pytest.raises(PromptError, match=match):
        prompt_set("file", CLASSES, write(tmp_path / "p.txt", text), [], None, 3)


def test_the_shipped_replica_label_map_scores_its_18_classes_through_the_class_map():
    panoptic21 = ClassSet.from_config(OmegaConf.load(config_dir() / "classes" / "panoptic21.yaml"))
    found = prompt_set("file", panoptic21, str(PROMPTS / "replica_label_map.csv"), [], str(MAPS / "replica.csv"), 1024)
    assert len(found.words) == 101 and found.evaluated.sum() == 18
    scored = {panoptic21.names[i] for i in np.flatnonzero(found.evaluated)}
    assert scored == set(panoptic21.names) - {"void", "refrigerator", "person", "otherprop"}
    assert found.class_ids[found.words.index("tv-screen")] == panoptic21.id_of("television")
    # a prompt not evaluated predicts no class, even where the class map would give it one
    assert found.class_ids[found.words.index("base-cabinet")] == -1


def test_a_label_map_in_the_published_layout_is_read_as_is(tmp_path):
    # the published file has an unnamed index column first
    text = ",id,prompt,evaluated,type\n0,1,wall,1,0\n1,2,sofa,1,1\n2,3,cushion,0,-1\n"
    found = prompt_set("file", CLASSES, write(tmp_path / "map.csv", text), [], None, 16)
    assert found.words == ["wall", "sofa", "cushion"] and found.class_ids.tolist() == [1, 4, -1]
    assert found.evaluated.tolist() == [False, True, False, False, True]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("id,prompt\n1,wall\n", "needs the columns id, prompt, evaluated"),
        ("id,prompt,evaluated,type\n1,wall,1,1\n", r"map\.csv:2: type '1' for 'wall', but 'wall' is stuff"),
        ("id,prompt,evaluated\n1,wall,yes\n", r"map\.csv:2: evaluated must be 0 or 1"),
        ("id,prompt,evaluated\n1,walls,1\n", r"map\.csv:2: evaluated prompt 'walls' is not a class of 'toy'"),
        ("id,prompt,evaluated\n1,wall,0\n", "no row has evaluated=1"),
        ("# a comment\nid,prompt,evaluated\n1,wall,1\n2,,0\n", r"map\.csv:4: an empty prompt"),
    ],
)
def test_bad_label_maps_are_refused_naming_the_row(tmp_path, text, match):
    with pytest.raises(PromptError, match=match):
        prompt_set("file", CLASSES, write(tmp_path / "map.csv", text), [], None, 16)


def test_synonyms_are_one_meaning_the_top_prompt_names_the_class_and_margins_are_between_classes():
    prompts = Prompts(["wall", "partition", "floor", "couch", "settee"], np.array([1, 1, 2, 4, 4]), np.eye(5))
    similarity = np.array(
        [
            [0.50, 0.49, 0.10, 0.0, 0.0],  # wall, its two prompts close: sure of the class all the same
            [0.10, 0.10, 0.20, 0.0, 0.6],  # settee -> sofa
            [0.10, 0.10, 0.20, 0.6, 0.0],  # couch -> sofa
            [0.10, 0.10, 0.20, 0.5, 0.5],
            [0.30, 0.00, 0.29, 0.0, 0.0],  # wall by a hair over floor: unsure
        ]
    )
    grouped, classes = prompts.by_class(similarity)
    assert classes.tolist() == [1, 2, 4]
    np.testing.assert_allclose(grouped[[0, 1, 4]], [[0.5, 0.1, 0.0], [0.1, 0.2, 0.6], [0.3, 0.29, 0.0]])
    segments = np.ones(5, np.int64)  # one instance, three of its five elements sofa
    pred = predict_labels(prompts, similarity, segments, Denoising("majority", "all", 1.0, 0.1), 0, CLASSES.thing_mask)
    assert pred.semantic.tolist() == [1, 4, 4, 4, 1]
    # the first wall element is sure (a margin of 0.4 over floor, not 0.01 over its synonym) and
    # keeps its class; the unsure one takes the instance's vote
    assert pred.denoised.tolist() == [1, 4, 4, 4, 4]


def test_ground_truth_of_unscored_classes_is_left_out():
    semantic, instance = np.array([0, 1, 2, 3, 4]), np.array([0, 0, 0, 7, 8])
    scored = Prompts(["wall", "sofa"], np.array([1, 4]), np.eye(2), np.array([False, True, False, False, True]))
    sem, inst = leave_out_unscored(semantic, instance, scored, 0)
    assert sem.tolist() == [0, 1, 0, 0, 4] and inst.tolist() == [0, 0, 0, 0, 8]
    every = Prompts(["wall", "sofa"], np.array([1, 4]), np.eye(2))
    assert leave_out_unscored(semantic, instance, every, 0)[0] is semantic


@pytest.mark.parametrize("name", ["panoptic21", "scannet20"])
def test_the_shipped_synonym_groups_name_every_class_of_their_set(name):
    classes = ClassSet.from_config(OmegaConf.load(config_dir() / "classes" / f"{name}.yaml"))
    found = prompt_set("file", classes, str(PROMPTS / f"{name}_synonyms.txt"), [], None, 1024)
    assert set(found.class_ids.tolist()) == set(range(len(classes))) - {classes.void_id}
    assert len(found.words) > len(classes)  # some classes have several phrases
