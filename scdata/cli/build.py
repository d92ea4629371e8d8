"""``scdata build RECIPE --out DIR``: build a dataset a recipe pins (docs/RECIPES.md)."""

from __future__ import annotations

import argparse
from typing import Any

from scdata.cli.common import die
from scdata.cli.logs import info


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "build",
        help="build a pinned dataset from a recipe (fetch, render, split, verify; resumable)",
        description=(
            "Build the dataset a recipe (a YAML file, or a built-in recipe: see --list) pins: "
            "fetch what is missing (resumable, every checksum verified before use), render, "
            "split and verify, recording the recipe's hash in every file written. A rerun is a "
            "no-op; a changed recipe rebuilds only what changed."
        ),
    )
    p.add_argument("recipe", nargs="?", help="recipe file or built-in recipe name")
    p.add_argument(
        "--out", default=None, help="output folder (default ./scdata-data/<recipe name>)"
    )
    p.add_argument("--list", action="store_true", help="list the built-in recipes: sizes, needs")
    p.add_argument(
        "--pin",
        action="store_true",
        help="after building, write the recorded hashes of unpinned sources into a recipe file",
    )
    p.add_argument(
        "--pin-to",
        default=None,
        metavar="FILE",
        help="recipe file --pin writes (default: the recipe file, or ./<name>.yaml for a built-in)",
    )
    p.add_argument(
        "--mirror",
        action="append",
        default=[],
        metavar="NAME=URL",
        help="serve the recipe's {NAME} URLs from URL instead (e.g. ycb=http://host/mirror)",
    )
    p.add_argument("-j", "--jobs", type=int, default=1, help="render worker processes")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds per network read")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from scdata.fetch import FetchError
    from scdata.recipes import (
        BuildError,
        RecipeError,
        build,
        builtin_recipe_names,
        list_text,
        load_recipe,
        pin_recipe,
    )

    say = info

    try:
        if args.list:
            print(list_text([load_recipe(n) for n in builtin_recipe_names()]))
            return 0
        if not args.recipe:
            return die("scdata build: give a RECIPE (a file or a built-in name; --list shows them)")
        if args.jobs < 1:
            return die(f"-j/--jobs must be >= 1, got {args.jobs}")
        mirrors = {}
        for m in args.mirror:
            name, eq, url = m.partition("=")
            if not eq or not name or not url.startswith(("http://", "https://")):
                return die(f"--mirror {m!r}: expected NAME=http(s)://URL")
            mirrors[name] = url
        recipe = load_recipe(args.recipe)
        out = Path(args.out) if args.out else Path("scdata-data") / recipe.name
        res = build(
            recipe,
            out,
            mirrors=mirrors,
            jobs=args.jobs,
            progress=not args.no_progress,
            log=say,
            timeout=args.timeout,
        )
        print(res.text())
        if args.pin:
            _, msgs = pin_recipe(recipe, out, args.pin_to)
            for m in msgs:
                print(m)
    except (RecipeError, BuildError, FetchError, OSError) as e:  # OSError: LockError, I/O
        return die(str(e), 1)
    return 0
