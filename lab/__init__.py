"""The lab: learning runs, the thesis's reproductions, trials and studies, their reports.

Runs (``runner``: train, evaluate, save a run folder; ``jobs``: many on several
processes; ``combine``), the reproductions of chapters 2 to 5 (``chapter2`` ...
``chapter5``, their plans in ``plans``, reports ``report2``/``report4``/``report5``,
``compare`` for before and after a change), the cooperative trials run on the
service (``trial``, ``game_trial``, their reports ``trial_report`` and
``game_report``; ``cooperation``, ``society_hosted`` and ``chaos``, studies over
many of them), and what they share (``optima``, ``stats``, ``plots``, ``thesis``).
The trials and studies start the service's processes (``broker.launch``) and read
what they leave on disk; the command line (``swarmtree.cli``) calls the rest.
"""
