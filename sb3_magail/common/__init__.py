"""Shared building blocks: K-FAC optimizer, multi-agent rollout buffer, helpers."""
