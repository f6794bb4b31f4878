"""``python -m guardian.beliefs``: print every belief's transition table."""

from guardian.beliefs import tables

print(tables())
