"""What a result directory holds and how it is written: summary.csv and manifest.json with the
versions and the machine, the temporary sibling, journal, commit and resume, one command per
directory, and which plug-in distributions a result used."""
