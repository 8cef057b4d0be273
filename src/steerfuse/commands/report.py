"""`steerfuse report`: Table I, or the parameter file's study (ablation, robustness), as
markdown, CSV and PNG beside the paper's figures."""

from __future__ import annotations

import argparse

from steerfuse.commands._common import add_params_argument, add_root_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_argument(parser)
    add_root_argument(parser)


def run(args: argparse.Namespace) -> int:
    from steerfuse.config import load_params

    params = load_params(args.params)
    if params.study.kind == "table1":
        from steerfuse.reports.table1 import write_table1

        written = write_table1(params, root=args.root)
    elif params.study.kind == "deploy":
        from steerfuse.reports.deploy import write_deploy_report

        written = write_deploy_report(params, root=args.root)
    elif params.study.kind == "closedloop":
        from steerfuse.closedloop.report import write_closed_loop_report

        written = write_closed_loop_report(params, root=args.root)
    else:
        from steerfuse.reports.studies import write_study_report

        written = write_study_report(params, root=args.root)
    for path in written:
        print(path)
    return 0
