// The slice of plotly.js the dashboard uses (plotly.js-dist-min ships no types).
declare module "plotly.js-dist-min" {
  export type Datum = number | string | null;

  export interface Trace {
    x: Datum[];
    y: Datum[];
    type?: "scatter";
    mode?: "lines" | "markers" | "lines+markers";
    name?: string;
    line?: { color?: string; width?: number; dash?: string; shape?: string };
    fill?: "none" | "tonexty" | "toself";
    fillcolor?: string;
    showlegend?: boolean;
    legendgroup?: string;
    hoverinfo?: string;
    connectgaps?: boolean;
    opacity?: number;
    customdata?: Datum[];
    text?: string[];
    hovertemplate?: string;
    marker?: { color?: string; symbol?: string; size?: number; line?: { width?: number; color?: string } };
  }

  export interface Layout {
    [key: string]: unknown;
  }

  export interface Config {
    [key: string]: unknown;
  }

  export function react(root: HTMLElement, data: Trace[], layout?: Layout, config?: Config): Promise<unknown>;
  export function purge(root: HTMLElement): void;

  const Plotly: { react: typeof react; purge: typeof purge };
  export default Plotly;
}
