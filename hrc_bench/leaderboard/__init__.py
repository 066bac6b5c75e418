"""The leaderboard: tables from validated results files, the suite table, the HTML page, the docs pages."""
