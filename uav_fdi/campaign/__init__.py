"""Flight campaigns: many flights from one spec, run in parallel, resumable, summarised.

``spec`` (the TOML campaign spec and each flight's identity), ``results``
(the append-only results file), ``runner`` (process pool, Dask, progress,
interruption), ``summary`` (confusion matrix, delays, false-alarm rate,
estimation RMSE), ``plots`` (figures).  The ``uav-fdi campaign`` command is
:mod:`uav_fdi.cli.campaign`.  See ``docs/campaigns.md``.

Example
-------
>>> from uav_fdi.campaign import parse_campaign
>>> spec = parse_campaign({"base": {"duration_s": 10.0, "trim": {"airspeed_mps": 25.0, "altitude_m": 100.0}},
...                        "sweep": {"seed": [1, 2, 3]}})
>>> [f.name for f in spec.flights]
['campaign-s1', 'campaign-s2', 'campaign-s3']
"""

from uav_fdi.campaign.runner import CampaignFailed, CampaignInterrupted, CampaignRun, run_campaign
from uav_fdi.campaign.spec import CampaignSpec, Flight, load_campaign, parse_campaign
from uav_fdi.campaign.summary import campaign_summary, format_summary

__all__ = ["CampaignSpec", "Flight", "load_campaign", "parse_campaign", "run_campaign", "CampaignRun",
           "CampaignInterrupted", "CampaignFailed", "campaign_summary", "format_summary"]
