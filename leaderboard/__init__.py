"""The leaderboard: competitors, evaluation protocol, verified submissions, tables."""
