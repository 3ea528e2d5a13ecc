"""What every report uses: self-contained HTML, the statistical tests, smoothing."""
