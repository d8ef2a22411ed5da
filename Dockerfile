# The logbalance study pipeline in a container:
#   docker build -t logbalance .
#   docker run --rm -v "$PWD/out:/out" logbalance run /app/studies/quickstart.toml --out /out/quickstart
FROM python:3.12-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    MPLBACKEND=Agg

WORKDIR /app
COPY pyproject.toml README.md ./
COPY cli ./cli
COPY plants ./plants
COPY systems ./systems
COPY studies ./studies
COPY reports ./reports
COPY analysis ./analysis
RUN pip install --no-cache-dir . \
    && useradd --create-home --uid 1000 logbalance
USER 1000
ENTRYPOINT ["logbalance"]
CMD ["--help"]
