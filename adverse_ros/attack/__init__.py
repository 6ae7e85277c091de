"""An attack campaign: its configuration, objectives, success rule, store, worker pool,
proposals, reruns and summary table."""
