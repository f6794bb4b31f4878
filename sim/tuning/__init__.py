"""``guardian tune``: an Optuna study of a preset's parameters, scored on campaigns, judged on a held-out seed.

spec.py reads and checks a tune file (config/tune/); study.py runs the study and writes its outputs.
"""
