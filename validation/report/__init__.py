"""Reports: JSON of every metric, Markdown summaries and PNG plots, for a campaign
(:mod:`.ships`, :mod:`.vehicles`), a surrogate against its plant (:mod:`.surrogate`) and the
captive job (:mod:`.pmm`); :mod:`.common` holds what they share."""
