# ONI Lab on one GPU machine: PostgreSQL, the backend (API + dashboard + the runs it starts),
# vLLM's OpenAI-compatible server, and a standalone trainer (profile `trainer`).
#
#   cp .env.example .env          # then edit: password, model folder, GPUs
#   docker compose up -d --build  # dashboard on http://localhost:${ONI_BACKEND_PORT}/
#   docker compose --profile trainer run --rm trainer   # one `oni train` outside the backend
#
# Every variable below comes from .env (documented in .env.example and docs/gpu.md).
# tests/unit/test_deployment_files.py checks this file against backend/settings.py, the `oni`
# CLI and docker/Dockerfile: names, ports, URLs, commands, volumes, image pins.
name: oni-lab

services:
  postgres:
    image: postgres:16.10-bookworm
    environment:
      POSTGRES_USER: ${POSTGRES_USER}
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD}
      POSTGRES_DB: ${POSTGRES_DB}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U \"$${POSTGRES_USER}\" -d \"$${POSTGRES_DB}\""]
      interval: 5s
      timeout: 5s
      retries: 20
    restart: unless-stopped

  vllm:
    # The vLLM of requirements/vllm.txt (`make vllm`), so both ways serve with the same release.
    image: vllm/vllm-openai:v0.33.0
    # The weights come from the mounted folder only: nothing is downloaded at run time.
    entrypoint: ["vllm", "serve"]
    command:
      - ${ONI_VLLM_MODEL}
      - --served-model-name
      - ${ONI_LLM_MODEL}
      - --host
      - 0.0.0.0
      - --port
      - "8000"
      - --tensor-parallel-size
      - ${ONI_VLLM_GPU_COUNT}
      - --gpu-memory-utilization
      - ${ONI_VLLM_GPU_MEMORY_UTILIZATION}
      - --max-model-len
      - ${ONI_VLLM_MAX_MODEL_LEN}
    environment:
      HF_HUB_OFFLINE: "1"
      TRANSFORMERS_OFFLINE: "1"
    volumes:
      - ${ONI_VLLM_MODEL_DIR}:/models:ro
    expose:
      - "8000"
    ipc: host  # vLLM's workers share tensors through /dev/shm
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: ${ONI_VLLM_GPU_COUNT}
              capabilities: [gpu]
    healthcheck:
      test: ["CMD", "python3", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=4)"]
      interval: 10s
      timeout: 5s
      retries: 6
      start_period: 15m  # loading an 8B model (and CUDA graphs) takes minutes
    restart: unless-stopped

  backend:
    build:
      context: .
      dockerfile: docker/Dockerfile
      target: backend
    image: oni-lab:0.1.0
    command: ["oni", "serve", "--no-llm"]
    environment:
      ONI_DATABASE_URL: postgresql+psycopg://${POSTGRES_USER}:${POSTGRES_PASSWORD}@postgres:5432/${POSTGRES_DB}
      ONI_DATA_DIR: /data
      ONI_HOST: 0.0.0.0
      ONI_PORT: "8000"
      ONI_LLM_URL: http://vllm:8000/v1
      ONI_LLM_MODEL: ${ONI_LLM_MODEL}
      # How trainers reach the backend: they run inside this container, or beside it (trainer).
      ONI_PUBLIC_URL: http://backend:8000
      ONI_MAX_LOCAL_RUNS: ${ONI_MAX_LOCAL_RUNS}
      ONI_LOG_LEVEL: ${ONI_LOG_LEVEL}
    ports:
      - "${ONI_BACKEND_PORT}:8000"
    volumes:
      - oni-data:/data
    depends_on:
      postgres:
        condition: service_healthy
      # Not service_healthy: the dashboard comes up at once; annotators retry with backoff
      # until vLLM has loaded the model, and training goes on meanwhile.
      vllm:
        condition: service_started
    # Runs launched with "device": "gpu" train in this container (the local scheduler).
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: all
              capabilities: [gpu]
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4)"]
      interval: 10s
      timeout: 5s
      retries: 6
      start_period: 60s
    # Stopping the backend leaves runs alive (a restarted backend adopts them), but stopping the
    # container ends every process in it: a run stopped that way is marked failed on restart.
    stop_grace_period: 30s
    restart: unless-stopped

  trainer:
    profiles: ["trainer"]
    build:
      context: .
      dockerfile: docker/Dockerfile
      target: trainer
    image: oni-lab-trainer:0.1.0
    command:
      - oni
      - train
      - --out
      - /data/standalone/${ONI_TRAINER_NAME}
      - --task
      - ${ONI_TRAINER_TASK}
      - --method
      - ${ONI_TRAINER_METHOD}
      - --steps
      - ${ONI_TRAINER_STEPS}
      - --device
      - gpu
      - --preset
      - cdgpt5
      - --llm-url
      - http://vllm:8000/v1
      - --llm-model
      - ${ONI_LLM_MODEL}
    volumes:
      - oni-data:/data
    depends_on:
      vllm:
        condition: service_healthy
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: all
              capabilities: [gpu]

volumes:
  pgdata:
  oni-data:
