"""Analysis of finished runs: the paper's figures beside ours (`paper`), plots, and traces rebuilt
from frame logs (`logtrace`). Above the harness; below the tools."""
