"""Robustness campaigns: campaign files, parallel resumable runner, result store, reports."""
