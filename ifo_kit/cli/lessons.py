"""``pipeline`` (execute the lesson notebooks headlessly) and ``site`` (the executed
notebooks and the report as HTML pages).
"""

from __future__ import annotations

from ifo_kit.cli import common


def add_pipeline(sub) -> None:
    p = sub.add_parser("pipeline", help="execute the lesson notebooks headlessly, in order")
    p.add_argument("--profile", default=None, choices=common.profiles(),
                   help="quick (default, or $IFO_PROFILE), full, paper")
    p.add_argument("--out", default="output", type=common.folder,
                   help="folder for executed notebooks and artifacts (default output)")
    p.add_argument("--notebooks", nargs="*", default=None, help="a subset, by file name")
    p.set_defaults(func=_cmd_pipeline)


def _cmd_pipeline(args) -> int:
    from ifo_kit.domains import current_profile
    from ifo_kit.pipeline import NOTEBOOKS, run_pipeline

    run_pipeline(args.out, args.profile or current_profile(), args.notebooks or NOTEBOOKS)
    return 0


def add_site(sub) -> None:
    p = sub.add_parser("site", help="the executed notebooks and the report (docs/) as HTML "
                       "pages, with an index: OUT/site/index.html")
    p.add_argument("--out", "--output", default="output", type=common.folder,
                   help="the pipeline's folder: reads OUT/notebooks, writes OUT/site "
                   "(default output); --output is another spelling")
    p.set_defaults(func=_cmd_site)


def _cmd_site(args) -> int:
    from ifo_kit.pipeline import write_site

    print("site written to", write_site(args.out))
    return 0
