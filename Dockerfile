FROM python:3.11-slim
WORKDIR /opt/gcs-swarm
COPY pyproject.toml README.md ./
COPY gcs_swarm ./gcs_swarm
COPY sim_bridge ./sim_bridge
COPY missions ./missions
RUN pip install --no-cache-dir . && python -c "import gcs_swarm.mavlink"  # generates the dialect once
ENV MPLBACKEND=Agg
ENTRYPOINT ["gcs-swarm"]
CMD ["fly", "missions/paper/sitl-crop-field.yaml", "--speed", "max", "--out", "/tmp/out"]
