"""Splits: assignment with guarantees, split files + manifest, the reader, info / verify, import."""

from __future__ import annotations

from scdata.splits.assign import (
    SPLITS,
    Assignment,
    ObjectInfo,
    SplitConfig,
    SplitError,
    SplitLists,
    assign,
    check_assignment,
)
from scdata.splits.inspect import Problem, format_info, info, verify
from scdata.splits.lists import (
    assignment_to_json,
    assignment_to_yaml_dict,
    parse_json_lists,
    parse_yaml_lists,
    read_list_file,
)
from scdata.splits.reader import (
    DEFAULT_INPUT_POINTS,
    Sample,
    Split,
    SplitFileError,
    fixed_size,
    open_split,
)
from scdata.splits.torch_dataset import SplitDataset, collate
from scdata.splits.writer import make_splits, scan_shards, write_splits

__all__ = [
    "DEFAULT_INPUT_POINTS",
    "SPLITS",
    "Assignment",
    "ObjectInfo",
    "Problem",
    "Sample",
    "Split",
    "SplitConfig",
    "SplitDataset",
    "SplitError",
    "SplitFileError",
    "SplitLists",
    "assign",
    "assignment_to_json",
    "assignment_to_yaml_dict",
    "check_assignment",
    "collate",
    "fixed_size",
    "format_info",
    "info",
    "make_splits",
    "open_split",
    "parse_json_lists",
    "parse_yaml_lists",
    "read_list_file",
    "scan_shards",
    "verify",
    "write_splits",
]
