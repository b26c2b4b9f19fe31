"""Robustness campaigns: campaign files, parallel resumable runner, result store, reports.

The pieces (import them from their modules; this package imports nothing so that worker
processes start fast)::

    from gaitopt.campaign.spec import load_campaign      # TOML file -> CampaignSpec (validated)
    from gaitopt.campaign.expand import expand           # spec -> [RunSpec(index, key, params)]
    from gaitopt.campaign.run import run_campaign        # run what the store lacks -> summary
    from gaitopt.campaign.store import Store             # SQLite result database
    from gaitopt.campaign.export import export           # rows -> .csv / .parquet
    from gaitopt.campaign.report import write_report     # database -> report.md + PNG plots

    summary = run_campaign(load_campaign("sims/table2.toml"), "table2.db", workers=2)

Runners (what one run does) are named in :mod:`gaitopt.campaign.runners`; worker processes
and the Dask task live in :mod:`gaitopt.campaign.worker`, executors in
:mod:`gaitopt.campaign.executors`. The file format is documented in ``sims/README.md``.
"""
