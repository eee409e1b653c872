"""Campaigns: a path, a robot and a controller flown over a parameter grid crossed with random
perturbations and seeds, on Dask (:mod:`experiments.engine`), every finished flight a row of a
Parquet table on disk.

Public API::

    campaign(path, robot=..., controller=..., grid=..., vary=..., samples=..., out=...)
    read_table(out)          # the table as a pandas DataFrame (= pandas.read_parquet(out/flights))
    campaign_figure(frame, path)
    CampaignSpec, CampaignInterrupted      # each flight an experiments.pipeline.FlightSpec
"""

from experiments.campaigns.figure import campaign_figure
from experiments.campaigns.run import CampaignInterrupted, campaign
from experiments.campaigns.spec import CampaignSpec
from experiments.campaigns.table import read_table

__all__ = ["CampaignInterrupted", "CampaignSpec", "campaign", "campaign_figure",
           "read_table"]
