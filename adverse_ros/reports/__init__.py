"""Pictures and reports for people.

``views``: single episodes (camera frames, the best attack's view, trajectories, painted
patterns). ``build_report``: the HTML + Markdown report of one or more campaigns.
"""
from .views import (attack_view, camera_frames, draw_roads, painted_views, side_by_side,
                    trajectories)
from .builder import Report, build_report

__all__ = ["attack_view", "camera_frames", "draw_roads", "painted_views", "side_by_side",
           "trajectories", "Report", "build_report"]
