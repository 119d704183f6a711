"""The trainer's side of the backend : it ships the run dir's records to the ingest API
and brings label overrides and warm-start labels back.

    client.py    the HTTP client of the trainer endpoints (timeouts, error classes)
    spool.py     byte ranges of the run dir's jsonl files, and the committed read offsets
    reporter.py  the reporter thread of ``oni train`` and ``oni report`` (replay)
    follow.py    the annotator's warm start and override polling
    events.py    run events appended to events.jsonl
    cli.py       ``oni report``
"""
